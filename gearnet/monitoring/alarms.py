"""Alarms along a unit's history and what they achieve: false alarms per healthy inspection,
units alarmed before failure, detection lead time and the severity at the first alarm.

A *unit track* is one test unit's monitored inspections in time order (after its baseline):
their times, whether each alarmed, the truth (healthy or not, true severity) and the unit's
failure time (NaN if it never fails within the observation).  Definitions (``metrics.json``):

* ``false_alarm_rate`` - alarms on healthy inspections / healthy inspections, over all units;
* ``units_failed`` - units whose failure is observed;
* ``units_alarmed_before_failure`` - of those, units with an alarm on a faulty inspection before
  the failure (the *detection*: an alarm before initiation is a false alarm, not a detection);
* ``detection_lead_h`` - median over the detected units of failure time - first detection;
* ``severity_at_alarm`` - per fault mode, the median true severity at the first detection.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["UnitTrack", "first_detection", "alarm_summary"]


@dataclass(frozen=True)
class UnitTrack:
    """One unit's monitored inspections (time order) and their truth."""

    unit: int
    mode: str | None
    """The unit's fault mode (None: it never initiates)."""
    time_h: np.ndarray
    alarm: np.ndarray
    """bool per inspection: the monitor alarmed."""
    healthy: np.ndarray
    """bool per inspection: no fault yet (truth)."""
    true_severity: np.ndarray
    failure_h: float
    """The observed failure time [h]; NaN when the unit does not fail within the observation."""

    def __post_init__(self) -> None:
        n = np.asarray(self.time_h).shape[0]
        for name in ("alarm", "healthy", "true_severity"):
            if np.asarray(getattr(self, name)).shape != (n,):
                raise ValueError(f"UnitTrack {self.unit}: {name} must have one value per inspection ({n})")


def first_detection(track: UnitTrack) -> int | None:
    """Index of the first alarm on a faulty inspection before the failure, None if there is none."""
    hit = np.flatnonzero(np.asarray(track.alarm, bool) & ~np.asarray(track.healthy, bool)
                         & (np.asarray(track.time_h) < (track.failure_h if math.isfinite(track.failure_h)
                                                         else np.inf)))
    return int(hit[0]) if hit.size else None


def alarm_summary(tracks: Sequence[UnitTrack]) -> dict:
    """The alarm metrics of the module docstring over ``tracks`` (JSON-ready)."""
    if not tracks:
        raise ValueError("alarm_summary: no unit tracks")
    healthy = np.concatenate([np.asarray(t.healthy, bool) for t in tracks])
    alarms = np.concatenate([np.asarray(t.alarm, bool) for t in tracks])
    n_healthy = int(healthy.sum())
    failed = [t for t in tracks if math.isfinite(t.failure_h)]
    leads, sev = [], {}
    detected = 0
    for t in failed:
        k = first_detection(t)
        if k is None:
            continue
        detected += 1
        leads.append(t.failure_h - float(t.time_h[k]))
        sev.setdefault(str(t.mode), []).append(float(t.true_severity[k]))
    return {
        "false_alarm_rate": float(alarms[healthy].mean()) if n_healthy else None,
        "false_alarms": int(alarms[healthy].sum()),
        "healthy_inspections": n_healthy,
        "units_failed": len(failed),
        "units_alarmed_before_failure": detected,
        "detection_lead_h": float(np.median(leads)) if leads else None,
        "severity_at_alarm": {m: float(np.median(v)) for m, v in sorted(sev.items())},
    }
