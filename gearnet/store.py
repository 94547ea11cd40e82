"""The HDF5 signal store: one file per dataset, written by the generator and the importers.

Layout (see ``docs/store.md``)::

    /signals       float32 [N, channels, samples], chunked along N
    /label         int64   [N]   class index into attrs["class_names"]
    /fault         str     [N]   fault name (e.g. "healthy", "broken")
    /severity      str     [N]   JSON object of the fault's severity parameters (SI units)
    /run_id        int64   [N]   realisation (simulated run or recording block); splits group on it
    /unit_id       int64   [N]   physical gear set (simulated: one pinion + gear with its own
                                 manufacturing deviations, used over several runs); -1 unknown
    /speed_rpm     float64 [N]
    /load_nm       float64 [N]
    /load_pct      float64 [N]   load in percent of a rig's range (recordings), NaN where unknown
    /start_sample  int64   [N]   first sample of the segment within its run/recording
    /source        str     [N]   where the segment came from (run tag or recording file name)
    /tacho_s       float64 [N][] optional (RAGGED_FIELDS): tachometer pulse times (s from the
                                 segment's first sample) of the monitored shaft, the pulses in the
                                 segment and the nearest one on either side; /tacho_gear_s the
                                 gear shaft's (simulated stores); attrs tacho_pulses_per_rev, ...
    attrs: fs_hz, class_names (JSON), channel_names (JSON), segment_samples, gearnet_version,
           seed, config_yaml (the fully resolved generator/import config), kind ("simulated"/"recorded")

Writing is atomic (:mod:`gearnet.utils.atomic`): :class:`SignalStoreWriter` writes
``<path>.tmp-<pid>`` and renames it to the final name only when closed without error, so an
interrupted or failed write (Ctrl-C included) never leaves a partial file under the final name.
:class:`SignalStore` opens the file lazily and reopens it in each process, so it is safe to hand
to DataLoader worker processes.

Integrity: every numeric dataset is written with HDF5's Fletcher-32 checksum filter (a damaged
chunk fails to read), and the attribute ``content_sha256`` holds the SHA-256 of each dataset's
content as written (JSON ``{dataset: hex}``).  The variable-length string columns cannot carry
an HDF5 filter ("not suitable for filters"); they, and a chunk zeroed together with its own
checksum (Fletcher-32 of zeros is zero), are caught by the content hash.  The reader checks the
metadata hashes on every open and the ``signals`` hash on open up to :data:`VERIFY_ON_OPEN_BYTES`
(above it, on request: ``SignalStore(path, verify=True)`` or :meth:`SignalStore.verify`).
Stores written before these checks existed have no ``content_sha256`` and are read unchecked.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
from collections.abc import Sequence
from typing import Any

import h5py
import numpy as np

from gearnet import __version__
from gearnet.utils.atomic import check_output, commit, remove_stale_temporaries, temporary_path
from gearnet.utils.interrupts import raise_if_terminated

_STR = h5py.string_dtype(encoding="utf-8")
META_FIELDS: dict[str, Any] = {
    "label": np.int64,
    "fault": _STR,
    "severity": _STR,
    "run_id": np.int64,
    "unit_id": np.int64,
    "speed_rpm": np.float64,
    "load_nm": np.float64,
    "load_pct": np.float64,
    "start_sample": np.int64,
    "source": _STR,
}
#: Optional per-segment columns of any length (HDF5 variable-length float64): tachometer pulse
#: times, s from the segment's first sample (docs/store.md, "Tachometer").
RAGGED_FIELDS = ("tacho_s", "tacho_gear_s")
_RAGGED = h5py.vlen_dtype(np.float64)
REQUIRED_ATTRS = ("fs_hz", "class_names", "channel_names", "segment_samples")
HASH_ATTR = "content_sha256"
#: Up to this many bytes of ``signals``, opening a store verifies their content hash (33 MB:
#: 0.17 s instead of 0.015 s on the 2-core development machine); larger stores verify on
#: request (``verify=True``).
VERIFY_ON_OPEN_BYTES = 512 * 2**20
_HASH_BLOCK_BYTES = 32 * 2**20


class StoreError(ValueError):
    """A store file that cannot be used: not HDF5, truncated, or damaged since it was written."""


def _hash_update(h, values: np.ndarray, dtype) -> None:
    """Feed one block of a dataset's values to a hash, in a layout independent of h5py's."""
    if dtype is _RAGGED:  # per row: its length, then its values (float64, little-endian)
        for v in values:
            row = np.ascontiguousarray(v, dtype="<f8")
            h.update(row.size.to_bytes(8, "little"))
            h.update(row.tobytes())
    elif dtype is _STR:
        for v in values:
            b = v if isinstance(v, bytes) else str(v).encode("utf-8")
            h.update(len(b).to_bytes(8, "little"))
            h.update(b)
    else:
        h.update(np.ascontiguousarray(values, dtype=np.dtype(dtype).newbyteorder("<")).tobytes())


class SignalStoreWriter:
    """Streams segments into a new store; use as a context manager.

    Parameters
    ----------
    path : destination ``.h5`` file.
    fs_hz : sampling rate of the stored signals in Hz.
    class_names : names of the label indices, in order.
    channel_names : one name per channel.
    segment_samples : samples per segment.
    attrs : extra file attributes (``seed``, ``config_yaml``, ``kind``, ...).
    overwrite : replace an existing file (only once the new one is complete).
    ragged_fields : optional per-segment columns of :data:`RAGGED_FIELDS` this store has (every
        :meth:`append` then gives them, one float64 array per segment).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        fs_hz: float,
        class_names: Sequence[str],
        channel_names: Sequence[str],
        segment_samples: int,
        attrs: dict[str, Any] | None = None,
        overwrite: bool = False,
        chunk_segments: int = 64,
        ragged_fields: Sequence[str] = (),
    ) -> None:
        unknown = sorted(set(ragged_fields) - set(RAGGED_FIELDS))
        if unknown:
            raise ValueError(f"ragged_fields {unknown}: expected a subset of {list(RAGGED_FIELDS)}")
        self.ragged_fields = tuple(ragged_fields)
        self.path = check_output(path, overwrite=overwrite, what="signal store")
        if not np.isfinite(fs_hz) or fs_hz <= 0:
            raise ValueError(f"fs_hz must be a positive finite number, got {fs_hz!r}")
        if int(segment_samples) < 1:
            raise ValueError(f"segment_samples must be >= 1, got {segment_samples!r}")
        if not class_names:
            raise ValueError("class_names must not be empty")
        if not channel_names:
            raise ValueError("channel_names must not be empty")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temporaries(self.path)
        self.tmp_path = temporary_path(self.path)
        self.n_channels = len(channel_names)
        self.segment_samples = int(segment_samples)
        self.n_classes = len(class_names)
        self._file = h5py.File(self.tmp_path, "w")
        self._closed = False
        try:
            self._init_layout(fs_hz, class_names, channel_names, attrs, chunk_segments)
        except BaseException:
            self.abort()
            raise

    def _init_layout(self, fs_hz, class_names, channel_names, attrs, chunk_segments) -> None:
        f = self._file
        f.attrs["fs_hz"] = float(fs_hz)
        f.attrs["class_names"] = json.dumps(list(class_names))
        f.attrs["channel_names"] = json.dumps(list(channel_names))
        f.attrs["segment_samples"] = self.segment_samples
        f.attrs["gearnet_version"] = __version__
        self.set_attrs(**(attrs or {}))
        chunk = (max(1, int(chunk_segments)), self.n_channels, self.segment_samples)
        f.create_dataset(
            "signals",
            shape=(0, self.n_channels, self.segment_samples),
            maxshape=(None, self.n_channels, self.segment_samples),
            dtype=np.float32,
            chunks=chunk,
            fletcher32=True,
        )
        for name, dtype in META_FIELDS.items():
            # HDF5 refuses filters on variable-length strings; the content hash covers them
            f.create_dataset(name, shape=(0,), maxshape=(None,), dtype=dtype, chunks=(4096,),
                             fletcher32=dtype is not _STR)
        for name in self.ragged_fields:  # variable length: no filter either; the hash covers them
            f.create_dataset(name, shape=(0,), maxshape=(None,), dtype=_RAGGED, chunks=(1024,))
        self._hashes = {name: hashlib.sha256()
                        for name in ("signals", *META_FIELDS, *self.ragged_fields)}
        self.n_segments = 0

    def set_attrs(self, **attrs: Any) -> None:
        """Set file attributes (numbers and strings as they are, anything else as JSON)."""
        if self._closed:
            raise ValueError(f"{self.path}: the writer is closed")
        for key, value in attrs.items():
            self._file.attrs[key] = (
                value if isinstance(value, (int, float, str, np.number)) else json.dumps(value)
            )

    def append(
        self,
        signals: np.ndarray,
        *,
        label: int | np.ndarray,
        fault: str | Sequence[str],
        severity: dict | str | Sequence[str] = "{}",
        run_id: int | np.ndarray,
        unit_id: int | np.ndarray = -1,
        speed_rpm: float | np.ndarray = float("nan"),
        load_nm: float | np.ndarray = float("nan"),
        load_pct: float | np.ndarray = float("nan"),
        start_sample: int | np.ndarray | None = None,
        source: str | Sequence[str] = "",
        **ragged: Sequence[np.ndarray],
    ) -> None:
        """Append ``signals`` [n, channels, samples]; scalar metadata is broadcast to all n; the
        store's ``ragged_fields`` (keyword arguments) give one float64 array per segment."""
        raise_if_terminated()
        x = np.asarray(signals)
        if x.ndim != 3 or x.shape[1:] != (self.n_channels, self.segment_samples):
            raise ValueError(
                f"signals must have shape [n, {self.n_channels}, {self.segment_samples}], got {x.shape}"
            )
        n = x.shape[0]
        if n == 0:
            return
        if isinstance(severity, dict):
            severity = json.dumps(severity, sort_keys=True)
        if start_sample is None:
            start_sample = np.arange(n) * self.segment_samples
        columns = {
            "label": label,
            "fault": fault,
            "severity": severity,
            "run_id": run_id,
            "unit_id": unit_id,
            "speed_rpm": speed_rpm,
            "load_nm": load_nm,
            "load_pct": load_pct,
            "start_sample": start_sample,
            "source": source,
        }
        if set(ragged) != set(self.ragged_fields):
            raise ValueError(f"{self.path}: append needs exactly the store's ragged fields "
                             f"{list(self.ragged_fields)}, got {sorted(ragged)}")
        rows = {}
        for name, values in ragged.items():
            if len(values) != n:
                raise ValueError(f"{name}: expected one array per segment ({n}), got {len(values)}")
            rows[name] = [np.asarray(v, dtype=np.float64).reshape(-1) for v in values]
        labels = np.broadcast_to(np.asarray(label), (n,))
        if labels.min() < 0 or labels.max() >= self.n_classes:
            raise ValueError(f"label must be in [0, {self.n_classes - 1}], got {np.unique(labels)}")
        f = self._file
        start = self.n_segments
        x32 = x.astype(np.float32, copy=False)
        f["signals"].resize(start + n, axis=0)
        f["signals"][start:] = x32
        self._hashes["signals"].update(np.ascontiguousarray(x32, dtype="<f4").tobytes())
        for name, value in columns.items():
            dtype = META_FIELDS[name]
            arr = np.asarray(value, dtype=object if dtype is _STR else dtype)
            arr = np.broadcast_to(arr, (n,))
            f[name].resize(start + n, axis=0)
            f[name][start:] = arr
            _hash_update(self._hashes[name], arr, dtype)
        for name, values in rows.items():
            arr = np.empty(n, dtype=_RAGGED)
            for k, v in enumerate(values):
                arr[k] = v
            f[name].resize(start + n, axis=0)
            # write_direct: slice assignment would turn equal-length rows into a 2-D array
            f[name].write_direct(arr, dest_sel=np.s_[start : start + n])
            _hash_update(self._hashes[name], values, _RAGGED)
        self.n_segments += n

    def close(self) -> pathlib.Path:
        """Finish the file and rename it to its final name."""
        if self._closed:
            return self.path
        try:
            raise_if_terminated()
        except BaseException:
            self.abort()
            raise
        self._file.attrs["n_segments"] = self.n_segments
        self._file.attrs[HASH_ATTR] = json.dumps({k: h.hexdigest() for k, h in self._hashes.items()})
        try:
            self._file.close()
        except BaseException:
            self.tmp_path.unlink(missing_ok=True)
            self._closed = True
            raise
        self._closed = True
        commit(self.tmp_path, self.path)  # removes the temporary file if the rename fails
        return self.path

    def abort(self) -> None:
        """Discard the partial file (the final name is never touched)."""
        if self._closed:
            return
        try:
            self._file.close()
        finally:
            self._closed = True
            self.tmp_path.unlink(missing_ok=True)

    def __enter__(self) -> SignalStoreWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:  # any error, KeyboardInterrupt included
            self.abort()


class SignalStore:
    """Lazy, process-safe reader of a signal store.

    The HDF5 handle is opened on first access in the current process (and reopened after a
    fork or pickling), so one instance can be shared with DataLoader workers.
    """

    def __init__(self, path: str | os.PathLike, *, verify: bool | None = None) -> None:
        """``verify``: check the content hash of ``signals`` on open (None: only up to
        :data:`VERIFY_ON_OPEN_BYTES`; the metadata hashes are always checked)."""
        self.path = pathlib.Path(path)
        if not self.path.exists():
            raise FileNotFoundError(f"signal store {self.path} does not exist")
        if self.path.is_dir():
            raise IsADirectoryError(f"signal store {self.path} is a folder, expected an .h5 file")
        self._file: h5py.File | None = None
        self._pid: int | None = None
        f = self._open()
        missing = [a for a in REQUIRED_ATTRS if a not in f.attrs] + [
            d for d in ("signals", "label", "run_id") if d not in f
        ]
        if missing:
            raise ValueError(f"{self.path} is not a gearnet signal store: missing {missing}")
        self.attrs: dict[str, Any] = {k: _decode(v) for k, v in f.attrs.items()}
        self.fs_hz = float(self.attrs["fs_hz"])
        self.class_names: list[str] = json.loads(self.attrs["class_names"])
        self.channel_names: list[str] = json.loads(self.attrs["channel_names"])
        self.segment_samples = int(self.attrs["segment_samples"])
        self.n_segments = int(f["signals"].shape[0])
        self._meta_cache: dict[str, np.ndarray] = {}
        big = f["signals"].size * 4 > VERIFY_ON_OPEN_BYTES
        try:
            if self.attrs.get("n_segments") is not None and int(self.attrs["n_segments"]) != self.n_segments:
                raise StoreError(f"signal store {self.path} is damaged: {self.n_segments} segments, but "
                                 f"{self.attrs['n_segments']} were written")
            self.verify(signals=not big if verify is None else bool(verify))
        except StoreError:
            self.close()
            raise

    # -- integrity ---------------------------------------------------------------------------
    def verify(self, signals: bool = True) -> bool:
        """Check the datasets against the ``content_sha256`` attribute written with them.

        Raises :class:`StoreError` naming the first dataset that differs; returns False for a
        store that has no hashes (written before they existed), True when everything matches.
        ``signals=False`` checks only the metadata columns (fast).
        """
        stored = self.attrs.get(HASH_ATTR)
        if stored is None:
            return False
        expected = json.loads(stored)
        f = self._open()
        for name, digest in expected.items():
            if name == "signals" and not signals:
                continue
            if name not in f:
                raise StoreError(f"signal store {self.path} is damaged: dataset {name!r} is missing")
            if self._digest(name) != digest:
                raise StoreError(
                    f"signal store {self.path} is damaged: dataset {name!r} differs from the content "
                    "it was written with (content_sha256 mismatch); regenerate or re-import the file"
                )
        return True

    def _digest(self, name: str) -> str:
        ds = self._open()[name]
        dtype = _STR if name in META_FIELDS and META_FIELDS[name] is _STR else ds.dtype
        if name in RAGGED_FIELDS:
            dtype = _RAGGED
        row_bytes = max(1, int(np.prod(ds.shape[1:], dtype=np.int64)) * ds.dtype.itemsize)
        step = max(1, _HASH_BLOCK_BYTES // row_bytes)
        h = hashlib.sha256()
        for start in range(0, ds.shape[0], step):
            _hash_update(h, self._checked_read(ds, slice(start, start + step)), dtype)
        return h.hexdigest()

    def _checked_read(self, ds, index):
        """``ds[index]``, with HDF5 checksum failures turned into a :class:`StoreError`."""
        try:
            return ds[index]
        except OSError as exc:
            raise StoreError(f"signal store {self.path} is damaged: reading {ds.name.lstrip('/')!r} "
                             f"failed ({exc}); regenerate or re-import the file") from None

    # -- file handle -------------------------------------------------------------------------
    def _open(self) -> h5py.File:
        pid = os.getpid()
        if self._file is None or self._pid != pid:
            try:
                self._file = h5py.File(self.path, "r")
            except OSError as exc:
                size = self.path.stat().st_size if self.path.exists() else 0
                raise StoreError(
                    f"signal store {self.path} ({size} bytes) is not a readable HDF5 file "
                    f"(truncated, still being written, or another format): {_h5_reason(exc)}"
                ) from None
            self._pid = pid
        return self._file

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_file"] = None
        state["_pid"] = None
        return state

    def close(self) -> None:
        if self._file is not None and self._pid == os.getpid():
            self._file.close()
        self._file = None

    def __enter__(self) -> SignalStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- data --------------------------------------------------------------------------------
    def __len__(self) -> int:
        return self.n_segments

    @property
    def n_channels(self) -> int:
        return len(self.channel_names)

    def read(self, index: int | slice | Sequence[int] | np.ndarray) -> np.ndarray:
        """Signals for ``index`` as float32: [channels, samples] for an int, else [n, C, S]."""
        ds = self._open()["signals"]
        if isinstance(index, (int, np.integer)):
            i = int(index)
            if not -self.n_segments <= i < self.n_segments:
                raise IndexError(f"segment {i} out of range for {self.path} ({self.n_segments} segments)")
            return self._checked_read(ds, i)
        if isinstance(index, slice):
            return self._checked_read(ds, index)
        idx = np.asarray(index, dtype=np.int64)
        if idx.size == 0:
            return np.empty((0, self.n_channels, self.segment_samples), np.float32)
        if idx.min() < 0 or idx.max() >= self.n_segments:
            raise IndexError(f"segment indices out of range for {self.path} ({self.n_segments} segments)")
        # h5py fancy indexing needs increasing indices: read sorted unique, then reorder.
        uniq, inverse = np.unique(idx, return_inverse=True)
        if uniq.size > 0 and uniq[-1] - uniq[0] + 1 == uniq.size:
            block = self._checked_read(ds, slice(int(uniq[0]), int(uniq[-1]) + 1))
        else:
            block = self._checked_read(ds, uniq)
        return block[inverse]

    def meta(self, name: str) -> np.ndarray:
        """One per-segment metadata column (cached): label, fault, severity, run_id, ..."""
        if name not in META_FIELDS:
            raise KeyError(f"unknown metadata field {name!r}; valid: {sorted(META_FIELDS)}")
        if name not in self._meta_cache:
            f = self._open()
            if name not in f:
                raise KeyError(f"{self.path} has no per-segment field {name!r}")
            arr = self._checked_read(f[name], slice(None))
            if arr.dtype == object:
                arr = np.array([v.decode() if isinstance(v, bytes) else v for v in arr], dtype=object)
            self._meta_cache[name] = arr
        return self._meta_cache[name]

    def has_field(self, name: str) -> bool:
        """Whether the store has the per-segment dataset ``name`` (e.g. ``tacho_s``)."""
        return name in self._open()

    def ragged(self, name: str, indices: Sequence[int] | np.ndarray | None = None) -> list[np.ndarray]:
        """One optional ragged column (:data:`RAGGED_FIELDS`, cached): a float64 array per
        segment ``indices`` (default all)."""
        if name not in RAGGED_FIELDS:
            raise KeyError(f"unknown ragged field {name!r}; valid: {list(RAGGED_FIELDS)}")
        if name not in self._meta_cache:
            f = self._open()
            if name not in f:
                raise KeyError(f"{self.path} has no per-segment field {name!r}")
            arr = self._checked_read(f[name], slice(None))
            self._meta_cache[name] = [np.asarray(v, dtype=np.float64) for v in arr]
        rows = self._meta_cache[name]
        return list(rows) if indices is None else [rows[int(i)] for i in np.asarray(indices).reshape(-1)]

    @property
    def labels(self) -> np.ndarray:
        return self.meta("label")

    @property
    def run_ids(self) -> np.ndarray:
        return self.meta("run_id")

    def __repr__(self) -> str:
        return (
            f"SignalStore({str(self.path)!r}, segments={self.n_segments}, "
            f"channels={self.channel_names}, samples={self.segment_samples}, fs_hz={self.fs_hz:g}, "
            f"classes={self.class_names})"
        )


def _h5_reason(exc: OSError) -> str:
    """h5py's message without its boilerplate, e.g. 'truncated file: eof = 1000, ...'."""
    text = str(exc)
    if "(" in text and text.endswith(")"):
        text = text[text.index("(") + 1 : -1]
    return text


def _decode(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value
