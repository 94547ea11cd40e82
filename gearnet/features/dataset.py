"""Indicators over the signal store: a batched split pass and a ``torch.utils.data.Dataset``.

- :func:`compute_split_features` computes ``[n, channels, m]`` for a whole split in chunks (one
  vectorised pass per chunk), with an optional in-memory cache keyed on the store file (resolved
  path, mtime, size), the feature set and its settings, the shaft speeds, the index list and the
  invalid-segment policy.  ``m`` is 13 for ``feature_set="paper"`` (the default), 8 for ``"gear"``
  and 21 for ``"all"`` (:mod:`gearnet.features.feature_sets`).
- :class:`IndicatorDataset` computes one segment's indicators on the fly in ``__getitem__``,
  applies the standardiser (fitted on the training split) and the selection mask, and returns
  ``(features float32 [d], label int64)``.  It pickles cleanly, so multi-worker DataLoaders work
  (the store reopens its file in each worker).  ``full_batch()`` is the batched path.

Segments with NaN or inf: ``on_invalid="raise"`` raises :class:`InvalidSegmentError` naming the store
file, the segment index and the channel; ``on_invalid="drop"`` leaves them out and logs the count.
"""

from __future__ import annotations

import collections
import hashlib
import logging
import os
import pathlib
from collections.abc import Sequence

import numpy as np
import torch

from gearnet.features.feature_sets import (
    check_feature_set,
    check_rate_known,
    compute_feature_set,
    feature_names,
    needs_speed,
    segment_shaft_hz,
)
from gearnet.features.gear_metrics import GearSettings
from gearnet.features.indicators import IndicatorSettings, IndicatorWorkspace
from gearnet.features.selection import FeatureSelection
from gearnet.features.standardize import Standardizer
from gearnet.store import SignalStore

__all__ = ["InvalidSegmentError", "FeatureCache", "compute_split_features", "IndicatorDataset"]

log = logging.getLogger(__name__)

ON_INVALID = ("raise", "drop")


class InvalidSegmentError(ValueError):
    """A segment holds NaN or inf (or its indicators overflow)."""


class FeatureCache:
    """Small LRU of computed split features, keyed on (store file, settings, indices, policy)."""

    def __init__(self, max_entries: int = 8) -> None:
        if max_entries < 1:
            raise ValueError(f"max_entries must be >= 1, got {max_entries!r}")
        self.max_entries = int(max_entries)
        self._data: collections.OrderedDict = collections.OrderedDict()
        self.hits = 0
        self.misses = 0

    def get(self, key):
        """The cached value of ``key`` (marked most recently used, a hit), else None (a miss).

        Examples
        --------
        >>> cache = FeatureCache(max_entries=1)
        >>> cache.put("a", 1); cache.put("b", 2)
        >>> cache.get("a"), cache.get("b"), (cache.hits, cache.misses)
        (None, 2, (1, 1))
        """
        if key in self._data:
            self._data.move_to_end(key)
            self.hits += 1
            return self._data[key]
        self.misses += 1
        return None

    def put(self, key, value) -> None:
        """Store ``value`` under ``key`` as the most recently used entry; beyond ``max_entries``
        the least recently used entries are dropped."""
        self._data[key] = value
        self._data.move_to_end(key)
        while len(self._data) > self.max_entries:
            self._data.popitem(last=False)

    def clear(self) -> None:
        """Drop every entry and reset the hit and miss counters."""
        self._data.clear()
        self.hits = self.misses = 0

    def __len__(self) -> int:
        return len(self._data)


#: Process-wide default cache used by ``compute_split_features(cache=True)``; clear with ``.clear()``.
DEFAULT_CACHE = FeatureCache()


def _open(store: SignalStore | str | os.PathLike) -> SignalStore:
    return store if isinstance(store, SignalStore) else SignalStore(store)


def _check_indices(store: SignalStore, indices) -> np.ndarray:
    if indices is None:
        return np.arange(store.n_segments, dtype=np.int64)
    idx = np.asarray(indices)
    if idx.ndim != 1 or (idx.size and not np.issubdtype(idx.dtype, np.integer)):
        raise ValueError(f"indices must be a 1-D sequence of integers, got dtype {idx.dtype} shape {idx.shape}")
    idx = idx.astype(np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= store.n_segments):
        raise ValueError(f"indices must be in [0, {store.n_segments - 1}] for {store.path}, "
                         f"got range [{idx.min()}, {idx.max()}]")
    return idx


def _store_key(store: SignalStore) -> tuple:
    path = pathlib.Path(store.path).resolve()
    st = os.stat(path)
    return (str(path), st.st_mtime_ns, st.st_size)


def _invalid_message(store: SignalStore, seg: int, ch: int, x: np.ndarray) -> str:
    name = store.channel_names[ch] if ch < len(store.channel_names) else str(ch)
    what = "contains NaN or inf" if not np.isfinite(x).all() else "gives non-finite indicators (overflow)"
    return (f"{store.path}: segment {seg}, channel {ch} ({name!r}) {what}; "
            "set features.on_invalid=drop to skip such segments")


def _check_on_invalid(on_invalid: str) -> None:
    if on_invalid not in ON_INVALID:
        raise ValueError(f"on_invalid must be one of {list(ON_INVALID)}, got {on_invalid!r}")


def _pulses_per_segment(store: SignalStore, feature_set: str, pulses) -> list | None:
    """Tachometer pulses of every store segment (a list of ``store.n_segments``), or None."""
    if pulses is None or not needs_speed(feature_set):
        return None
    if len(pulses) != store.n_segments:
        raise ValueError(f"pulses must be one entry per store segment ({store.n_segments}), got {len(pulses)}")
    return list(pulses)


def _pulse_key(pulses: list | None):
    if pulses is None:
        return None
    h = hashlib.sha1()
    for p in pulses:
        a = np.zeros(0) if p is None else np.ascontiguousarray(p, dtype=np.float64)
        h.update(np.int64(a.size).tobytes())
        h.update(a.tobytes())
    return h.hexdigest()


def _shaft_per_segment(store: SignalStore, feature_set: str, shaft_hz, gear: GearSettings,
                       pulses: list | None = None) -> np.ndarray | None:
    """Shaft speed of every store segment for the angle-domain sets (None for ``paper``, and
    where every segment has tachometer pulses and no speed is given)."""
    if not needs_speed(feature_set):
        return None
    check_rate_known(store, feature_set)
    if shaft_hz is None and pulses is not None and all(p is not None for p in pulses):
        return None
    if shaft_hz is None:
        return segment_shaft_hz(store, teeth=gear.teeth)
    hz = np.asarray(shaft_hz, dtype=np.float64)
    if hz.ndim == 0:
        return segment_shaft_hz(store, shaft_hz=float(hz))
    if hz.shape != (store.n_segments,):
        raise ValueError(f"shaft_hz must be one value or one per store segment ({store.n_segments}), "
                         f"got shape {hz.shape}")
    if not (np.isfinite(hz).all() and (hz > 0).all()):
        raise ValueError("shaft_hz must be positive finite numbers of Hz")
    return hz


def compute_split_features(
    store: SignalStore | str | os.PathLike,
    indices: Sequence[int] | np.ndarray | None = None,
    settings: IndicatorSettings | None = None,
    *,
    batch_size: int = 256,
    device: str | torch.device = "cpu",
    on_invalid: str = "raise",
    cache: bool | FeatureCache = True,
    return_kept: bool = False,
    feature_set: str = "paper",
    gear: GearSettings | None = None,
    shaft_hz: float | np.ndarray | None = None,
    pulses: Sequence[np.ndarray | None] | None = None,
    pulses_per_rev: int = 1,
):
    """Features of the segments ``indices`` (default: all) of ``store``: float64 ``[n, C, m]``.

    ``batch_size`` segments are read and computed at a time.  With ``on_invalid="drop"`` the
    result has one row per *kept* segment; pass ``return_kept=True`` to also get the kept store
    indices (``(features, kept)``), to align labels.  ``feature_set`` is ``"paper"`` (the 13
    indicators), ``"gear"`` or ``"all"``; the latter two use ``gear`` and the shaft speed:
    ``shaft_hz`` one value, or one per **store** segment (length ``store.n_segments``), or
    ``None`` = the store's speed field (:func:`~gearnet.features.feature_sets.segment_shaft_hz`);
    ``pulses``: tachometer pulse times per **store** segment (``store.ragged("tacho_s")``;
    ``pulses_per_rev`` per revolution), which the TSA of those segments uses instead of a speed.
    """
    store = _open(store)
    settings = IndicatorSettings() if settings is None else settings
    check_feature_set(feature_set)
    gear = GearSettings() if gear is None else gear
    _check_on_invalid(on_invalid)
    if int(batch_size) < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size!r}")
    idx = _check_indices(store, indices)
    pulses = _pulses_per_segment(store, feature_set, pulses)
    hz_all = _shaft_per_segment(store, feature_set, shaft_hz, gear, pulses)
    cache_obj = cache if isinstance(cache, FeatureCache) else (DEFAULT_CACHE if cache else None)
    key = None
    if cache_obj is not None:
        digest = hashlib.sha1(idx.tobytes()).hexdigest()
        speed = None if hz_all is None else hashlib.sha1(np.ascontiguousarray(hz_all).tobytes()).hexdigest()
        key = (_store_key(store), settings, digest, idx.size, on_invalid,
               *(() if feature_set == "paper" else (feature_set, gear, speed, _pulse_key(pulses),
                                                     int(pulses_per_rev))))
        hit = cache_obj.get(key)
        if hit is not None:
            feats, kept = hit
            return (feats.copy(), kept.copy()) if return_kept else feats.copy()
    n_ch = store.n_channels
    out = np.empty((idx.size, n_ch, len(feature_names(feature_set, gear))), dtype=np.float64)
    ok = np.ones(idx.size, dtype=bool)
    bs = int(batch_size)
    workspace = IndicatorWorkspace()  # scratch buffers reused batch after batch
    for start in range(0, idx.size, bs):
        part = idx[start : start + bs]
        block = store.read(part)
        feats = compute_feature_set(torch.from_numpy(block).to(device), feature_set, settings, gear,
                                    fs_hz=store.fs_hz, shaft_hz=None if hz_all is None else hz_all[part],
                                    workspace=workspace,
                                    pulses=None if pulses is None else [pulses[i] for i in part],
                                    pulses_per_rev=pulses_per_rev)
        feats = feats.cpu().numpy()
        bad = ~np.isfinite(feats).all(-1)  # [b, C]
        if bad.any():
            if on_invalid == "raise":
                b, c = map(int, np.argwhere(bad)[0])
                raise InvalidSegmentError(_invalid_message(store, int(part[b]), c, block[b, c]))
            ok[start : start + part.size] = ~bad.any(-1)
        out[start : start + part.size] = feats
    n_bad = int((~ok).sum())
    if n_bad:
        log.warning("dropped %d of %d segment(s) of %s with NaN/inf (first: %s)", n_bad, idx.size,
                    store.path, idx[~ok][:10].tolist())
        out = out[ok]
    kept = idx[ok]
    if cache_obj is not None:
        cache_obj.put(key, (out.copy(), kept.copy()))
    return (out, kept) if return_kept else out


class IndicatorDataset(torch.utils.data.Dataset):
    """``(features, label)`` per segment, indicators computed on the fly.

    Parameters
    ----------
    store : a :class:`SignalStore` or its path.
    indices : store indices of this split (default all).
    settings : indicator variants.
    mask : a :class:`FeatureSelection` or a bool array [channels, m] (``m`` features per channel
        in the set: 13, 8 or 21); ``None`` keeps all ``channels * m`` candidates (channel-major).
    scaler : a fitted :class:`Standardizer`, fitted either on all candidates (``channels * m``
        features; applied before the mask) or on the selected ones (applied after).
    labels : labels for every store segment (length ``store.n_segments``) overriding
        ``store.labels``, e.g. the detection merge healthy/faulty.
    on_invalid : ``"raise"`` (error when a bad segment is read) or ``"drop"`` (the split is
        scanned once at construction and segments with NaN/inf are left out; count logged).
    feature_set, gear, shaft_hz, pulses, pulses_per_rev : the feature set and the angle-domain
        settings, as in :func:`compute_split_features` (resolved once, at construction).
    """

    def __init__(
        self,
        store: SignalStore | str | os.PathLike,
        indices: Sequence[int] | np.ndarray | None = None,
        settings: IndicatorSettings | None = None,
        mask: FeatureSelection | np.ndarray | None = None,
        scaler: Standardizer | None = None,
        *,
        labels: Sequence[int] | np.ndarray | None = None,
        on_invalid: str = "raise",
        scan_batch_size: int = 256,
        feature_set: str = "paper",
        gear: GearSettings | None = None,
        shaft_hz: float | np.ndarray | None = None,
        pulses: Sequence[np.ndarray | None] | None = None,
        pulses_per_rev: int = 1,
    ) -> None:
        self.store = _open(store)
        self.settings = IndicatorSettings() if settings is None else settings
        _check_on_invalid(on_invalid)
        self.on_invalid = on_invalid
        self.feature_set = check_feature_set(feature_set)
        self.gear = GearSettings() if gear is None else gear
        self.pulses = _pulses_per_segment(self.store, feature_set, pulses)
        self.pulses_per_rev = int(pulses_per_rev)
        self.shaft_hz = _shaft_per_segment(self.store, feature_set, shaft_hz, self.gear, self.pulses)
        n_per = len(feature_names(feature_set, self.gear))
        n_cand = self.store.n_channels * n_per
        if mask is None:
            self.select = np.arange(n_cand)
        else:
            m = mask.mask if isinstance(mask, FeatureSelection) else np.asarray(mask, dtype=bool)
            if m.shape != (self.store.n_channels, n_per):
                raise ValueError(f"mask must have shape [{self.store.n_channels}, {n_per}] (channels x features of "
                                 f"set {feature_set!r}), got {m.shape}")
            self.select = np.flatnonzero(m.reshape(-1))
            if self.select.size == 0:
                raise ValueError("mask selects no feature")
        self.scaler = scaler
        self._scale_before = False
        if scaler is not None:
            nf = scaler.n_features
            if nf == n_cand and (nf != self.select.size):
                self._scale_before = True
            elif nf != self.select.size:
                raise ValueError(f"scaler was fitted on {nf} features; expected {n_cand} (all candidates) "
                                 f"or {self.select.size} (selected)")
        if labels is None:
            self.labels = np.asarray(self.store.labels, dtype=np.int64)
        else:
            self.labels = np.asarray(labels, dtype=np.int64)
            if self.labels.shape != (self.store.n_segments,):
                raise ValueError(f"labels must have one entry per store segment ({self.store.n_segments}), "
                                 f"got shape {self.labels.shape}")
        self.indices = _check_indices(self.store, indices)
        if on_invalid == "drop":
            self.indices = self._drop_invalid(self.indices, scan_batch_size)

    def _drop_invalid(self, idx: np.ndarray, bs: int) -> np.ndarray:
        ok = np.ones(idx.size, dtype=bool)
        for start in range(0, idx.size, bs):
            block = self.store.read(idx[start : start + bs])
            ok[start : start + block.shape[0]] = np.isfinite(block).all(axis=(1, 2))
        n_bad = int((~ok).sum())
        if n_bad:
            log.warning("dropped %d of %d segment(s) of %s with NaN/inf (first: %s)", n_bad, idx.size,
                        self.store.path, idx[~ok][:10].tolist())
        return idx[ok]

    @property
    def n_features(self) -> int:
        """Model inputs per segment: the features the mask selects (all candidates without one)."""
        return int(self.select.size)

    def __len__(self) -> int:
        return int(self.indices.size)

    def transform(self, F: np.ndarray) -> np.ndarray:
        """Scaler + mask on feature arrays ``[n, channels, m]`` -> float64 ``[n, d]``."""
        flat = np.asarray(F, dtype=np.float64).reshape(F.shape[0], -1)
        if self.scaler is not None and self._scale_before:
            flat = self.scaler.transform(flat)
        flat = flat[:, self.select]
        if self.scaler is not None and not self._scale_before:
            flat = self.scaler.transform(flat)
        return flat

    def __getitem__(self, i: int):
        seg = int(self.indices[i])
        x = self.store.read(seg)
        F = compute_feature_set(torch.from_numpy(x)[None], self.feature_set, self.settings, self.gear,
                                fs_hz=self.store.fs_hz,
                                shaft_hz=None if self.shaft_hz is None else self.shaft_hz[seg : seg + 1],
                                pulses=None if self.pulses is None else self.pulses[seg : seg + 1],
                                pulses_per_rev=self.pulses_per_rev).numpy()
        bad = ~np.isfinite(F[0]).all(-1)
        if bad.any():
            c = int(np.flatnonzero(bad)[0])
            raise InvalidSegmentError(_invalid_message(self.store, seg, c, x[c]))
        feats = torch.from_numpy(self.transform(F)[0].astype(np.float32))
        return feats, torch.tensor(self.labels[seg], dtype=torch.int64)

    def full_batch(self, batch_size: int = 256, cache: bool | FeatureCache = True):
        """The whole split at once through :func:`compute_split_features`: ``(X float32 [n, d], y int64 [n])``."""
        F = compute_split_features(self.store, self.indices, self.settings, batch_size=batch_size,
                                   on_invalid="raise", cache=cache,
                                   feature_set=self.feature_set, gear=self.gear, shaft_hz=self.shaft_hz,
                                   pulses=self.pulses, pulses_per_rev=self.pulses_per_rev)
        X = torch.from_numpy(self.transform(F).astype(np.float32))
        return X, torch.from_numpy(self.labels[self.indices].copy())
