"""Reading a signal store: :class:`SignalStore` (lazy, checked on open, safe in DataLoader
workers; see :mod:`gearnet.store`)."""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
from collections.abc import Sequence
from typing import Any

import h5py
import numpy as np

from gearnet.store.format import (
    _HASH_BLOCK_BYTES,
    _RAGGED,
    _STR,
    ATTRS_HASH_ATTR,
    HASH_ATTR,
    HISTORY_FIELDS,
    META_FIELDS,
    RAGGED_FIELDS,
    REQUIRED_ATTRS,
    VERIFY_ON_OPEN_BYTES,
    StoreError,
    _attr_digests,
    _decode,
    _h5_reason,
    _hash_update,
    _positive,
)
from gearnet.utils.inputs import check_input_file

__all__ = ["SignalStore", "store_is_built"]


class SignalStore:
    """Lazy, process-safe reader of a signal store.

    The HDF5 handle is opened on first access in the current process (and reopened after a
    fork or pickling), so one instance can be shared with DataLoader workers.
    """

    def __init__(self, path: str | os.PathLike, *, verify: bool | None = None) -> None:
        """``verify``: check the content hash of ``signals`` on open (None: only up to
        :data:`VERIFY_ON_OPEN_BYTES`; the metadata hashes are always checked)."""
        self.path = pathlib.Path(path)
        if self.path.is_dir():
            raise IsADirectoryError(f"signal store {self.path} is a folder, expected an .h5 file")
        check_input_file(self.path, "signal store")  # missing, a broken link or a link loop: named
        self._file: h5py.File | None = None
        self._pid: int | None = None
        f = self._open()
        missing = [a for a in REQUIRED_ATTRS if a not in f.attrs] + [
            d for d in ("signals", "label", "run_id") if d not in f
        ]
        if missing:
            raise ValueError(f"{self.path} is not a gearnet signal store: missing {missing}")
        self.attrs: dict[str, Any] = {k: _decode(v) for k, v in f.attrs.items()}
        self._meta_cache: dict[str, np.ndarray] = {}
        try:
            self._check_attrs(f)
            self.fs_hz = _positive(self.attrs["fs_hz"], f"signal store {self.path}: attribute fs_hz",
                                   "a sampling rate in Hz")
            self.class_names: list[str] = self._names("class_names")
            self.channel_names: list[str] = self._names("channel_names")
            self.segment_samples = int(_positive(self.attrs["segment_samples"], f"signal store {self.path}: "
                                                 "attribute segment_samples", "a whole number of samples",
                                                 integer=True))
            self.n_segments = int(f["signals"].shape[0])
            big = f["signals"].size * 4 > VERIFY_ON_OPEN_BYTES
            if self.attrs.get("n_segments") is not None and int(self.attrs["n_segments"]) != self.n_segments:
                raise StoreError(f"signal store {self.path} is damaged: {self.n_segments} segments, but "
                                 f"{self.attrs['n_segments']} were written")
            self.verify(signals=not big if verify is None else bool(verify))
            self._check_consistency(f)
        except StoreError:
            self.close()
            raise

    def _check_attrs(self, f) -> None:
        """The attributes against their hashes (``attrs_sha256``), naming the first that differs."""
        stored = self.attrs.get(ATTRS_HASH_ATTR)
        if stored is None:
            return
        expected = self._json(ATTRS_HASH_ATTR, dict)
        actual = _attr_digests(f.attrs)
        for name in sorted(set(expected) | set(actual)):
            if expected.get(name) != actual.get(name):
                what = ("was removed" if name not in actual else "was added" if name not in expected
                        else f"differs from the value it was written with (now {self.attrs[name]!r})")
                raise StoreError(f"signal store {self.path} is damaged or was edited: attribute {name!r} "
                                 f"{what} ({ATTRS_HASH_ATTR} mismatch); regenerate or re-import the file")

    def _json(self, name: str, kind: type):
        """Attribute ``name`` parsed as JSON of type ``kind``; a StoreError naming it otherwise."""
        text = self.attrs.get(name)
        try:
            value = json.loads(text) if isinstance(text, str) else text
        except json.JSONDecodeError as exc:
            raise StoreError(f"signal store {self.path}: attribute {name} is not valid JSON ({exc.msg} at "
                             f"character {exc.pos}): {str(text)[:60]!r}") from None
        if not isinstance(value, kind):
            raise StoreError(f"signal store {self.path}: attribute {name} holds {type(value).__name__} "
                             f"{str(value)[:60]!r}; expected a JSON {kind.__name__}")
        return value

    def _names(self, name: str) -> list[str]:
        names = self._json(name, list)
        if not names or not all(isinstance(n, str) and n for n in names):
            raise StoreError(f"signal store {self.path}: attribute {name} = {names!r}; expected a list "
                             "of non-empty strings")
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise StoreError(f"signal store {self.path}: attribute {name} names {twice} more than once "
                             f"({names}); every name must be distinct")
        return names

    def _check_consistency(self, f) -> None:
        """Shapes and names against each other: one name per channel and per label, one length."""
        shape = f["signals"].shape
        where = f"signal store {self.path}"
        if len(shape) != 3:
            raise StoreError(f"{where}: signals have shape {list(shape)}; expected [segments, channels, samples]")
        if shape[1] != len(self.channel_names):
            raise StoreError(f"{where}: {shape[1]} channel(s) in signals but channel_names lists "
                             f"{len(self.channel_names)} ({self.channel_names})")
        if shape[2] != self.segment_samples:
            raise StoreError(f"{where}: segments of {shape[2]} samples, but attribute segment_samples "
                             f"says {self.segment_samples}")
        for name in (*META_FIELDS, *HISTORY_FIELDS):
            if name in f and f[name].shape != (shape[0],):
                raise StoreError(f"{where}: column {name!r} has shape {list(f[name].shape)}; expected "
                                 f"[{shape[0]}] (one value per segment)")
        labels = self.meta("label")
        if labels.size and (labels.min() < 0 or labels.max() >= len(self.class_names)):
            bad = sorted(set(np.unique(labels).tolist()) - set(range(len(self.class_names))))
            raise StoreError(f"{where}: labels {bad} have no class name: class_names lists "
                             f"{len(self.class_names)} ({self.class_names}) for labels 0..{len(self.class_names) - 1}")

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
        expected = self._json(HASH_ATTR, dict)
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
        """Close the HDF5 file if this process opened it; the next read opens it again."""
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
        """Number of channels per segment."""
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
        """One per-segment metadata column (cached): label, fault, severity, run_id, ... (a
        history store's :data:`~gearnet.store.format.HISTORY_FIELDS` too)."""
        if name not in META_FIELDS and name not in HISTORY_FIELDS:
            raise KeyError(f"unknown metadata field {name!r}; valid: {sorted(META_FIELDS)} (and in a "
                           f"history store {list(HISTORY_FIELDS)})")
        return self._cached_column(name, lambda arr: arr if arr.dtype != object else np.array(
            [v.decode() if isinstance(v, bytes) else v for v in arr], dtype=object))

    def _cached_column(self, name: str, convert):
        """The whole per-segment dataset ``name``, read once (checked) and ``convert``-ed."""
        if name not in self._meta_cache:
            f = self._open()
            if name not in f:
                raise KeyError(f"{self.path} has no per-segment field {name!r}")
            self._meta_cache[name] = convert(self._checked_read(f[name], slice(None)))
        return self._meta_cache[name]

    def has_field(self, name: str) -> bool:
        """Whether the store has the per-segment dataset ``name`` (e.g. ``tacho_s``)."""
        return name in self._open()

    def ragged(self, name: str, indices: Sequence[int] | np.ndarray | None = None) -> list[np.ndarray]:
        """One optional ragged column (:data:`RAGGED_FIELDS`, cached): a float64 array per
        segment ``indices`` (default all)."""
        if name not in RAGGED_FIELDS:
            raise KeyError(f"unknown ragged field {name!r}; valid: {list(RAGGED_FIELDS)}")
        rows = self._cached_column(name, lambda arr: [np.asarray(v, dtype=np.float64) for v in arr])
        return list(rows) if indices is None else [rows[int(i)] for i in np.asarray(indices).reshape(-1)]

    @property
    def labels(self) -> np.ndarray:
        """Class index of every segment, ``int64 [N]`` (the ``label`` column)."""
        return self.meta("label")

    @property
    def run_ids(self) -> np.ndarray:
        """Realisation (simulated run or recording block) of every segment, ``int64 [N]``."""
        return self.meta("run_id")

    def __repr__(self) -> str:
        return (
            f"SignalStore({str(self.path)!r}, segments={self.n_segments}, "
            f"channels={self.channel_names}, samples={self.segment_samples}, fs_hz={self.fs_hz:g}, "
            f"classes={self.class_names})"
        )


def store_is_built(path: pathlib.Path, attr: str, fingerprint: str) -> bool:
    """Whether the store a data set's settings name already exists, built from those settings.

    Parameters
    ----------
    path : pathlib.Path
        The store's path.
    attr : str
        The store attribute that holds the fingerprint of its settings and files.
    fingerprint : str
        The fingerprint of the settings and files asked for.

    Returns
    -------
    bool
        True for an existing store of that fingerprint, False where ``path`` does not exist.

    Raises
    ------
    ValueError
        An existing store built from other settings or files (it is never silently reused).
    """
    if not path.exists():
        return False
    with SignalStore(path) as store:
        found = store.attrs.get(attr)
    if found != fingerprint:
        raise ValueError(f"data.path={str(path)!r} holds a store built from other settings or files "
                         f"(fingerprint {found!r}, expected {fingerprint!r}); delete it or choose another data.path")
    return True
