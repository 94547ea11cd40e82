"""Writing a signal store: :class:`SignalStoreWriter` (streaming, atomic, hashed; see
:mod:`gearnet.store`)."""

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
from gearnet.store.format import (
    _RAGGED,
    _STR,
    ATTRS_HASH_ATTR,
    HASH_ATTR,
    HISTORY_FIELDS,
    META_FIELDS,
    RAGGED_FIELDS,
    _attr_digests,
    _hash_update,
)
from gearnet.utils.atomic import (
    OutOfSpaceError,
    check_free_space,
    check_output,
    commit,
    discard_h5,
    remove_stale_temporaries,
    temporary_path,
    write_failure,
)
from gearnet.utils.interrupts import raise_if_terminated

__all__ = ["SignalStoreWriter"]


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
    history : the store holds degradation histories: every :meth:`append` then gives each
        column of :data:`HISTORY_FIELDS` (inspection, time_h, true_severity, rul_h, failure_h,
        censored) as a keyword argument.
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
        history: bool = False,
    ) -> None:
        self.history_fields = tuple(HISTORY_FIELDS) if history else ()
        unknown = sorted(set(ragged_fields) - set(RAGGED_FIELDS))
        if unknown:
            raise ValueError(f"ragged_fields {unknown}: expected a subset of {list(RAGGED_FIELDS)}")
        self.ragged_fields = tuple(ragged_fields)
        self.path = check_output(path, overwrite=overwrite, what="signal store")
        self.overwrite = bool(overwrite)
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
        # the handles stay open while writing: a handle freed after each block flushed its chunk
        # cache in a finaliser, where a full disk's error is printed and lost instead of raised
        self._ds = {}
        self._ds["signals"] = f.create_dataset(
            "signals",
            shape=(0, self.n_channels, self.segment_samples),
            maxshape=(None, self.n_channels, self.segment_samples),
            dtype=np.float32,
            chunks=chunk,
            fletcher32=True,
        )
        for name, dtype in META_FIELDS.items():
            # HDF5 refuses filters on variable-length strings; the content hash covers them
            self._ds[name] = f.create_dataset(name, shape=(0,), maxshape=(None,), dtype=dtype,
                                              chunks=(4096,), fletcher32=dtype is not _STR)
        for name in self.history_fields:
            self._ds[name] = f.create_dataset(name, shape=(0,), maxshape=(None,), dtype=HISTORY_FIELDS[name],
                                              chunks=(4096,), fletcher32=True)
        for name in self.ragged_fields:  # variable length: no filter either; the hash covers them
            self._ds[name] = f.create_dataset(name, shape=(0,), maxshape=(None,), dtype=_RAGGED,
                                              chunks=(1024,))
        self._hashes = {name: hashlib.sha256()
                        for name in ("signals", *META_FIELDS, *self.history_fields, *self.ragged_fields)}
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
        **extra: Any,
    ) -> None:
        """Append ``signals`` [n, channels, samples]; scalar metadata is broadcast to all n; the
        store's ``ragged_fields`` (keyword arguments) give one float64 array per segment, and a
        history store's :data:`HISTORY_FIELDS` one value (or one per segment) each."""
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
        ragged = {k: v for k, v in extra.items() if k not in HISTORY_FIELDS}
        hist = {k: v for k, v in extra.items() if k in HISTORY_FIELDS}
        if set(hist) != set(self.history_fields):
            raise ValueError(f"{self.path}: append needs exactly the store's history fields "
                             f"{list(self.history_fields)}, got {sorted(hist)}")
        columns.update(hist)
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
        ds = self._ds
        start = self.n_segments
        x32 = x.astype(np.float32, copy=False)
        # a block that cannot fit: refused before HDF5 meets the full disk (metadata ~100 B/segment)
        self._check_space(x32.nbytes + 128 * n + sum(8 * v.size + 16 for r in rows.values() for v in r))
        try:
            ds["signals"].resize(start + n, axis=0)
            ds["signals"][start:] = x32
            self._hashes["signals"].update(np.ascontiguousarray(x32, dtype="<f4").tobytes())
            for name, value in columns.items():
                dtype = META_FIELDS[name] if name in META_FIELDS else HISTORY_FIELDS[name]
                arr = np.asarray(value, dtype=object if dtype is _STR else dtype)
                arr = np.broadcast_to(arr, (n,))
                ds[name].resize(start + n, axis=0)
                ds[name][start:] = arr
                _hash_update(self._hashes[name], arr, dtype)
            for name, values in rows.items():
                arr = np.empty(n, dtype=_RAGGED)
                for k, v in enumerate(values):
                    arr[k] = v
                ds[name].resize(start + n, axis=0)
                # write_direct: slice assignment would turn equal-length rows into a 2-D array
                ds[name].write_direct(arr, dest_sel=np.s_[start : start + n])
                _hash_update(self._hashes[name], values, _RAGGED)
        except (OSError, RuntimeError) as exc:  # h5py raises either for a failed write
            self.abort()
            raise write_failure(f"signal store {self.path}", exc, f"{start} segments") from None
        self.n_segments += n

    def _check_space(self, n_bytes: int) -> None:
        """Refuse a block that does not fit the free space (the temporary file is discarded)."""
        try:
            check_free_space(self.path, 1.05 * n_bytes + 2**20, what="signal store",
                             written=self.tmp_path.stat().st_size)
        except OutOfSpaceError:
            self.abort()
            raise

    def close(self) -> pathlib.Path:
        """Finish the file and commit it to its final name (:func:`gearnet.utils.atomic.commit`)."""
        if self._closed:
            return self.path
        try:
            raise_if_terminated()
        except BaseException:
            self.abort()
            raise
        try:
            self._file.attrs["n_segments"] = self.n_segments
            self._file.attrs[HASH_ATTR] = json.dumps({k: h.hexdigest() for k, h in self._hashes.items()})
            self._file.attrs[ATTRS_HASH_ATTR] = json.dumps(_attr_digests(self._file.attrs))
            self._file.flush()  # a full disk fails here, while the file can still be discarded
            self._ds = {}
            self._file.close()
        except (OSError, RuntimeError) as exc:
            self.abort()
            raise write_failure(f"signal store {self.path}", exc, f"{self.n_segments} segments") from None
        except BaseException:
            self.abort()
            raise
        self._closed = True
        # exclusive without overwrite: of two writers of one new store, one wins, the other is told
        commit(self.tmp_path, self.path, overwrite=self.overwrite, what="signal store")
        return self.path

    def abort(self) -> None:
        """Discard the partial file (the final name is never touched; see :func:`discard_h5`)."""
        if self._closed:
            return
        self._closed = True
        discard_h5(self._file, self.tmp_path, self.__dict__.pop("_ds", None))

    def __enter__(self) -> SignalStoreWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:  # any error, KeyboardInterrupt included
            self.abort()
