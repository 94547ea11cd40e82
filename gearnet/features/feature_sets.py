"""Feature sets (``features.set``) and the shaft speed the angle-domain metrics need.

- ``paper``: the 13 time-domain indicators of the paper (:data:`~gearnet.features.indicators.INDICATORS`);
- ``gear``: the 8 TSA-based gear metrics (:data:`~gearnet.features.gear_metrics.GEAR_METRICS`);
- ``all``: the 13 followed by the 8 (21 per channel);
- ``orders``: the 8 dimensionless order ratios of each shaft's TSA
  (:data:`~gearnet.features.shafts.ORDER_FEATURES`: shaft orders 1-3 and the first sidebands of
  mesh harmonics 1-3, each over its mesh amplitude, in log; NA4, FM4), on the same TSA as ``gear``.

Candidates are channel x feature pairs, channel-major, in the order of :func:`feature_names`.

The angle reference of the TSA (:func:`angle_reference`), first that applies; its name is the
``speed_source`` that ``metrics.json`` and the checkpoint record:

0. ``tachometer``: the store's tachometer pulses (field ``tacho_s``: simulated stores, and
   recordings imported with ``--tacho-column``), each revolution resampled between its pulses
   (MATLAB ``tsa(x, fs, tPulse)``); ``features.tacho=false`` skips them;
1. ``given``: a given speed (``data.shaft_hz``, ``gearnet predict --shaft-hz``), the same for
   every segment;
2. ``stored_speed``: the store's per-segment speed: ``shaft_hz`` (Hz) if the store has that
   field, else ``speed_rpm / 60`` (the simulated pinion speed, the realised mean over the
   segment; recordings store the rig speed when known);
3. ``spectrum_estimate``: with ``features.speed_estimate.enabled=true``, the spectrum estimate
   (:func:`~gearnet.features.angle.estimate_shaft_hz`) over the segments of each recording
   (store field ``source``), searched in ``[min_hz, max_hz]``.

The tachometer and the stored speed are those of the pinion in simulated stores (the monitored
gear of ``features.gear.teeth = 19``); an imported pulse channel is taken to be on the shaft of
the monitored gear.

A store whose sampling rate is unknown (``fs_hz_known = 0``, e.g. the SpectraQuest recording
imported without ``data.fs_hz``) is refused for the ``gear``/``all`` sets with a message that says
which settings are missing.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from gearnet.features.angle import estimate_shaft_hz
from gearnet.features.gear_metrics import GearSettings, compute_gear_metrics
from gearnet.features.indicators import (
    INDICATORS,
    IndicatorSettings,
    IndicatorWorkspace,
    compute_indicators,
)

__all__ = ["FEATURE_SETS", "GEAR_TRAIN_ATTR", "SPEED_SOURCES", "AngleReference", "gear_names", "store_shafts",
            "angle_reference", "check_feature_set",
           "check_rate_known", "checkpoint_entries", "compute_feature_set", "feature_names", "needs_speed",
           "segment_shaft_hz", "setup_feature_set"]

FEATURE_SETS: tuple[str, ...] = ("paper", "gear", "all", "orders")
SPEED_SOURCES: tuple[str, ...] = ("tachometer", "given", "stored_speed", "spectrum_estimate")


def check_feature_set(feature_set: str) -> str:
    """``feature_set`` if it is one of :data:`FEATURE_SETS` (``paper``, ``gear``, ``all``, ``orders``).

    Raises
    ------
    ValueError
        Another value, naming ``features.set`` and the valid ones.

    Examples
    --------
    >>> check_feature_set("gear")
    'gear'
    """
    if feature_set not in FEATURE_SETS:
        raise ValueError(f"features.set must be one of {list(FEATURE_SETS)}, got {feature_set!r}")
    return feature_set


def gear_names(gear: GearSettings | None = None, kind: str = "gear") -> tuple[str, ...]:
    """The gear metrics' names: :data:`GEAR_METRICS`, or ``"<shaft>:<metric>"`` for every shaft of
    ``gear.shafts`` (:func:`gearnet.features.shafts.shaft_metric_names`); ``kind="orders"``: those
    of the order ratios (:data:`~gearnet.features.shafts.ORDER_FEATURES`)."""
    from gearnet.features.shafts import kind_columns, shaft_metric_names

    if gear is None or not gear.shafts:
        return kind_columns(kind)
    return tuple(shaft_metric_names(gear.shafts, kind))


def feature_names(feature_set: str = "paper", gear: GearSettings | None = None) -> tuple[str, ...]:
    """Per-channel feature names of a set, in candidate order (the gear metrics per shaft of
    ``gear.shafts`` where it lists shafts)."""
    check_feature_set(feature_set)
    if feature_set == "paper":
        return INDICATORS
    if feature_set in ("gear", "orders"):
        return gear_names(gear, feature_set)
    return INDICATORS + gear_names(gear)


def needs_speed(feature_set: str) -> bool:
    """Whether the set contains angle-domain metrics (needs ``fs_hz`` and the shaft speed)."""
    return check_feature_set(feature_set) != "paper"


def compute_feature_set(
    x: torch.Tensor | np.ndarray,
    feature_set: str = "paper",
    settings: IndicatorSettings | None = None,
    gear: GearSettings | None = None,
    *,
    fs_hz: float | None = None,
    shaft_hz: float | np.ndarray | None = None,
    workspace: IndicatorWorkspace | None = None,
    pulses=None,
    pulses_per_rev: int = 1,
) -> torch.Tensor | np.ndarray:
    """Features of the set for windows ``[B, C, N]`` -> float64 ``[B, C, len(feature_names(set))]``
    (``workspace``: the indicators' scratch buffers, to reuse batch after batch); the gear metrics
    use each window's tachometer ``pulses`` where given, else ``shaft_hz`` (with ``gear.shafts``:
    those of the tachometer shaft, and the metrics per shaft)."""
    check_feature_set(feature_set)
    parts = []
    if feature_set in ("paper", "all"):
        parts.append(compute_indicators(x, settings, workspace=workspace))
    if feature_set in ("gear", "all", "orders"):
        kind = "orders" if feature_set == "orders" else "gear"
        if fs_hz is None or (shaft_hz is None and pulses is None):
            raise ValueError(f"features.set={feature_set} needs the sampling rate and the shaft speed "
                             f"or tachometer pulses (got fs_hz={fs_hz!r}, shaft_hz={shaft_hz!r})")
        if gear is not None and gear.shafts:
            from gearnet.features.shafts import compute_shaft_metrics

            parts.append(compute_shaft_metrics(x, fs_hz, gear.shafts, gear, shaft_hz=shaft_hz, pulses=pulses,
                                               pulses_per_rev=pulses_per_rev, kind=kind))
        else:
            from gearnet.features.shafts import kind_columns, orders_from_tsa

            parts.append(compute_gear_metrics(x, fs_hz, shaft_hz, gear, pulses=pulses, pulses_per_rev=pulses_per_rev,
                                              from_tsa=orders_from_tsa if kind == "orders" else None,
                                              n_columns=len(kind_columns(kind))))
    if len(parts) == 1:
        return parts[0]
    if isinstance(parts[0], np.ndarray):
        return np.concatenate(parts, axis=-1)
    return torch.cat(parts, dim=-1)


def _speed_field(store) -> tuple[str, np.ndarray] | None:
    """The store's per-segment shaft speed in Hz and the field it came from (None if absent)."""
    for name, to_hz in (("shaft_hz", 1.0), ("speed_rpm", 1.0 / 60.0)):
        try:
            values = np.asarray(store.meta(name), dtype=np.float64)
        except KeyError:
            continue
        return name, values * to_hz
    return None


def check_rate_known(store, feature_set: str) -> None:
    """Refuse a store with an unknown sampling rate for the angle-domain sets."""
    if needs_speed(feature_set) and int(store.attrs.get("fs_hz_known", 1)) == 0:
        raise ValueError(
            f"{store.path}: the sampling rate of this store is unknown (fs_hz_known = 0; fs_hz = "
            f"{store.fs_hz:g} is a placeholder), and features.set={feature_set} needs it and the shaft "
            f"speed: give the rate (data.fs_hz=... when importing) and the shaft speed (data.shaft_hz=..., "
            f"or features.speed_estimate.enabled=true), or use features.set=paper"
        )


def segment_shaft_hz(
    store,
    indices: np.ndarray | None = None,
    *,
    shaft_hz: float | None = None,
    estimate: Mapping[str, Any] | None = None,
    teeth: int = 19,
) -> np.ndarray:
    """Shaft speed (Hz) of each segment ``indices`` of ``store`` (see the module docstring)."""
    idx = np.arange(store.n_segments) if indices is None else np.asarray(indices, dtype=np.int64)
    if shaft_hz is not None:
        hz = float(shaft_hz)
        if not (math.isfinite(hz) and hz > 0):
            raise ValueError(f"data.shaft_hz must be a positive number of Hz, got {shaft_hz!r}")
        return np.full(idx.size, hz)
    est = dict(estimate or {})
    found = _speed_field(store)
    if found is not None:
        name, values = found
        v = values[idx]
        if np.isfinite(v).all() and (v > 0).all():
            return v
    if est.get("enabled"):
        return _estimate_per_source(store, idx, teeth, est)
    where = "has no speed field (shaft_hz or speed_rpm)" if found is None else (
        f"has no valid {found[0]} for segment {int(idx[~(np.isfinite(found[1][idx]) & (found[1][idx] > 0))][0])}")
    raise ValueError(
        f"{store.path} {where}; the angle-domain features need the shaft speed: give data.shaft_hz=... "
        f"(Hz of the shaft carrying the monitored gear) or set features.speed_estimate.enabled=true"
    )


def _estimate_per_source(store, idx: np.ndarray, teeth: int, est: Mapping[str, Any]) -> np.ndarray:
    lo, hi = est.get("min_hz"), est.get("max_hz")
    if lo is None or hi is None:
        raise ValueError("features.speed_estimate needs min_hz and max_hz (the search range of the shaft speed, Hz)")
    try:
        sources = np.asarray(store.meta("source")).astype(str)
    except KeyError:
        sources = np.asarray([str(r) for r in store.run_ids])
    try:
        starts = np.asarray(store.meta("start_sample"), dtype=np.int64)
    except KeyError:
        starts = np.arange(store.n_segments)
    channel = int(est.get("channel", 0))
    out = np.empty(idx.size)
    for src in np.unique(sources[idx]):
        members = np.flatnonzero(sources == src)
        members = members[np.argsort(starts[members], kind="stable")][: int(est.get("max_segments", 64))]
        signal = store.read(members)[:, channel, :].reshape(-1)
        try:
            hz = estimate_shaft_hz(signal, store.fs_hz, teeth, min_hz=float(lo), max_hz=float(hi),
                                   n_harmonics=int(est.get("n_harmonics", 3)))
        except ValueError as exc:  # the estimate knows no recording: name it
            raise ValueError(f"features.speed_estimate: recording {str(src)!r} of {store.path}: {exc}") from None
        out[sources[idx] == src] = hz
    return out


@dataclasses.dataclass
class AngleReference:
    """What locates the shaft angle of every store segment: ``source`` (:data:`SPEED_SOURCES`),
    ``shaft_hz`` per segment (the mean speed; from the pulses with the tachometer) and, with the
    tachometer, ``pulses`` per segment (s from its first sample) and ``pulses_per_rev``."""

    source: str
    shaft_hz: np.ndarray
    pulses: list | None = None
    pulses_per_rev: int = 1


def angle_reference(store, *, shaft_hz: float | None = None, estimate: Mapping[str, Any] | None = None,
                    teeth: int = 19, tacho: bool = True, max_jump: float | None = None) -> AngleReference:
    """The angle reference of every segment of ``store`` (module docstring, first that applies).
    Tachometer pulses are checked (:func:`~gearnet.features.tacho.check_pulses`): fewer than two
    around a segment, or an interval jump beyond ``max_jump``, is an error naming the store and
    the segment."""
    from gearnet.features.tacho import MAX_PULSE_JUMP, check_pulses, pulse_speed_hz

    if tacho and store.has_field("tacho_s"):
        ppr = int(store.attrs.get("tacho_pulses_per_rev", 1))
        pulses = store.ragged("tacho_s")
        sources = _sources(store)
        jump = MAX_PULSE_JUMP if max_jump is None else float(max_jump)
        for i, p in enumerate(pulses):
            check_pulses(p, max_jump=jump, where=f"{store.path}: segment {i} ({sources[i]})")
        return AngleReference("tachometer", np.array([pulse_speed_hz(p, ppr) for p in pulses]), pulses, ppr)
    if shaft_hz is not None:
        return AngleReference("given", segment_shaft_hz(store, shaft_hz=shaft_hz))
    found = _speed_field(store)
    hz = segment_shaft_hz(store, estimate=estimate, teeth=teeth)
    valid = found is not None and np.isfinite(found[1]).all() and (found[1] > 0).all()
    return AngleReference("stored_speed" if valid else "spectrum_estimate", hz)


def _sources(store) -> np.ndarray:
    try:
        return np.asarray(store.meta("source")).astype(str)
    except KeyError:
        return np.asarray([f"run {r}" for r in store.run_ids])


#: the store attribute of a recorded gear train: JSON ``{"stages": [[driving, driven], ...],
#: "names": [shaft, ...], "slowest_input_hz": f}`` (teeth of each stage, input first; the
#: tachometer on the input shaft)
GEAR_TRAIN_ATTR = "gear_train_json"


def store_shafts(store) -> list[dict[str, Any]]:
    """The shafts of the gear train a store records (attribute :data:`GEAR_TRAIN_ATTR`, written
    by :func:`gearnet.io.phm2009.ensure_store`), from its teeth by
    :func:`gearnet.features.shafts.gear_train_shafts` at its rate, as mappings; ``[]`` where it
    records none (simulated stores: one shaft)."""
    import json

    from gearnet.features.shafts import gear_train_shafts

    raw = store.attrs.get(GEAR_TRAIN_ATTR)
    if not raw:
        return []
    try:
        train = json.loads(raw)
        shafts = gear_train_shafts([tuple(st) for st in train["stages"]], list(train["names"]),
                                   float(train["slowest_input_hz"]), float(store.fs_hz))
    except (TypeError, ValueError, KeyError) as exc:
        raise ValueError(f"{store.path}: attribute {GEAR_TRAIN_ATTR} is not a gear train "
                         f"(stages, names, slowest_input_hz): {exc}") from None
    return [dataclasses.asdict(sh) for sh in shafts]


def setup_feature_set(feature_set: str | None, store, *, gear: Mapping[str, Any] | None = None,
                      shaft_hz: float | None = None, speed_estimate: Mapping[str, Any] | None = None,
                      tacho: bool = True) -> tuple[str, GearSettings, AngleReference | None]:
    """The feature set, its gear settings and the angle reference of ``store``'s segments,
    checked against the store.

    Parameters
    ----------
    feature_set : str or None
        ``paper``, ``gear`` or ``all`` (None: ``paper``); ``features.set``.
    store : SignalStore
        The store the features are computed from.
    gear : mapping, optional
        :class:`~gearnet.features.gear_metrics.GearSettings` overrides (``features.gear``); without
        ``shafts`` (or with ``shafts: null``) the store's own gear train (:func:`store_shafts`:
        the PHM 2009 stores'), and ``shafts: []`` one shaft.
    shaft_hz : float, optional
        The shaft speed of every segment [Hz] when the store gives none (``data.shaft_hz``).
    speed_estimate : mapping, optional
        The spectrum estimate of the speed where the store has no tachometer or stored speed
        (``features.speed_estimate``: ``enabled`` and its settings).
    tacho : bool
        Use the store's tachometer pulses where it has them (``features.tacho``).

    Returns
    -------
    tuple
        ``(feature_set, GearSettings, AngleReference or None)``; None for the ``paper`` set,
        which needs no angle.

    Raises
    ------
    ValueError
        An unknown set, a set that needs a known sampling rate on a store without one, or bad
        tachometer pulses (naming the store and the segment).
    """
    feature_set = check_feature_set(str(feature_set or "paper"))
    gear = dict(gear or {})
    if gear.get("shafts") is None:  # not given: the store's gear train, if it records one
        gear["shafts"] = store_shafts(store)
    gear_settings = GearSettings.from_mapping(gear)
    if not needs_speed(feature_set):
        return feature_set, gear_settings, None
    check_rate_known(store, feature_set)
    ref = angle_reference(store, shaft_hz=shaft_hz, estimate=speed_estimate, teeth=gear_settings.teeth,
                          tacho=bool(tacho))
    return feature_set, gear_settings, ref


def checkpoint_entries(feature_set: str, gear: GearSettings, ref: AngleReference | np.ndarray | None,
                       train_idx: np.ndarray) -> dict[str, Any]:
    """What inference needs to recompute the set (plain numbers, strings, dicts: ``weights_only`` safe).

    ``shaft_hz``: the median training-segment speed (Hz), the default speed for ``gearnet predict``
    (``--shaft-hz`` or a tachometer channel override it); ``None`` for the ``paper`` set.
    ``speed_source``: what located the shaft angle in training (:data:`SPEED_SOURCES`)."""
    out: dict[str, Any] = {"feature_set": feature_set, "gear_settings": gear.to_dict(), "shaft_hz": None,
                           "speed_source": None}
    if isinstance(ref, AngleReference):
        out["speed_source"] = ref.source
        out["tacho_pulses_per_rev"] = int(ref.pulses_per_rev) if ref.pulses is not None else None
        ref = ref.shaft_hz
    if ref is not None and len(train_idx):
        out["shaft_hz"] = float(np.median(np.asarray(ref)[np.asarray(train_idx)]))
    return out
