"""The signal store's format: its columns and attributes, content hashing, decoding of
attribute values (shared by :mod:`gearnet.store.writer` and :mod:`gearnet.store.reader`)."""

from __future__ import annotations

import hashlib
import json
import math
from typing import Any

import h5py
import numpy as np

__all__ = [
    "META_FIELDS", "RAGGED_FIELDS", "HISTORY_FIELDS", "REQUIRED_ATTRS", "HASH_ATTR", "ATTRS_HASH_ATTR",
    "VERIFY_ON_OPEN_BYTES",
    "StoreError",
]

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
#: Optional per-segment numeric columns of a degradation-history store (``data=histories``, docs/store.md
#: "Histories"): the inspection's index within its unit and its time of operation [h], the true
#: severity (0 healthy .. 1 at failure), the true remaining life and failure time [h] (NaN for a
#: unit that never fails) and whether the unit's failure lies beyond its observation (1) or not (0).
HISTORY_FIELDS: dict[str, Any] = {
    "inspection": np.int64,
    "time_h": np.float64,
    "true_severity": np.float64,
    "rul_h": np.float64,
    "failure_h": np.float64,
    "censored": np.int64,
}
_RAGGED = h5py.vlen_dtype(np.float64)
REQUIRED_ATTRS = ("fs_hz", "class_names", "channel_names", "segment_samples")
HASH_ATTR = "content_sha256"
ATTRS_HASH_ATTR = "attrs_sha256"
#: Up to this many bytes of ``signals``, opening a store verifies their content hash (33 MB:
#: 0.17 s instead of 0.015 s on the 2-core development machine); larger stores verify on
#: request (``verify=True``).
VERIFY_ON_OPEN_BYTES = 512 * 2**20
_HASH_BLOCK_BYTES = 32 * 2**20


class StoreError(ValueError):
    """A store file that cannot be used: not HDF5, truncated, or damaged since it was written."""


def _attr_digests(attrs) -> dict[str, str]:
    """``{name: sha256}`` of every attribute but the two hash attributes, from the values as read
    back by h5py (type and value, so 2560 and 2560.0 differ)."""
    out = {}
    for key in sorted(attrs):
        if key in (HASH_ATTR, ATTRS_HASH_ATTR):
            continue
        v = _decode(attrs[key])
        if isinstance(v, np.ndarray):
            v = v.tolist()
        text = json.dumps([type(v).__name__, float.hex(v) if isinstance(v, float) else v], default=str)
        out[key] = hashlib.sha256(text.encode("utf-8")).hexdigest()
    return out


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



def _h5_reason(exc: OSError) -> str:
    """h5py's message without its boilerplate, e.g. 'truncated file: eof = 1000, ...'."""
    text = str(exc)
    if "(" in text and text.endswith(")"):
        text = text[text.index("(") + 1 : -1]
    return text


def _positive(value: Any, what: str, expected: str, integer: bool = False) -> float:
    """``value`` as a positive finite number (a whole one with ``integer``), else a StoreError."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not (math.isfinite(number) and number > 0) or (integer and number != int(number)):
        raise StoreError(f"{what} = {value!r}; expected a positive number ({expected})")
    return number


def _decode(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value
