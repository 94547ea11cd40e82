"""Tachometer pulse times: found in a pulse channel, checked, cut per window (plain NumPy).

Shared by the layers that meet a tachometer: ``io`` (``gearnet import --tacho-column``),
``features`` (the tachometer TSA, :mod:`gearnet.features.tacho`), ``physics`` (the simulated
tachometer) and ``deploy`` (``gearnet predict``).  Times are in seconds.

- :func:`pulses_from_signal` -- rising crossings of a threshold in a pulse channel, with
  hysteresis, located between samples.
- :func:`check_pulses` -- at least two pulses, and no interval jumping by more than
  :data:`MAX_PULSE_JUMP` against its neighbour (a lost or a spurious pulse); errors name where.
- :func:`window_pulses` -- per window, its pulses and the nearest one on either side, in s from
  the window's first sample (what the store keeps per segment, docs/store.md).
- :func:`pulse_speed_hz` -- the mean shaft speed over a run of pulses.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MAX_PULSE_JUMP", "pulses_from_signal", "check_pulses", "window_pulses", "pulse_speed_hz"]

#: Largest ratio between consecutive pulse intervals a pulse channel may show: a revolution
#: taking 1.5x (or 1/1.5 of) the one before is a lost or spurious pulse, not a rig's speed change.
MAX_PULSE_JUMP = 1.5


def pulses_from_signal(signal: np.ndarray, fs_hz: float, *, threshold: float | None = None,
                       hysteresis: float | None = None) -> np.ndarray:
    """Times (s from the first sample) of the rising crossings of ``threshold`` in a pulse
    channel ``signal [n]``.

    ``threshold`` default: midway between the 1st and 99th percentiles of the channel;
    ``hysteresis`` default: a quarter of that spread (the signal must fall below
    ``threshold - hysteresis`` before the next pulse counts, so noise on an edge is one pulse).
    Each crossing is located by linear interpolation between the two samples around it."""
    x = np.asarray(signal, dtype=np.float64).reshape(-1)
    if x.size < 2 or not np.isfinite(x).all():
        raise ValueError("the pulse channel must hold at least 2 finite samples")
    lo, hi = np.percentile(x, [1.0, 99.0])
    thr = 0.5 * (lo + hi) if threshold is None else float(threshold)
    hys = 0.25 * (hi - lo) if hysteresis is None else float(hysteresis)
    above = x >= thr
    low = np.flatnonzero(x < thr - hys)  # samples that re-arm the detector
    times, last = [], -1
    for i in np.flatnonzero(above[1:] & ~above[:-1]) + 1:  # rising crossings of the threshold
        k = int(np.searchsorted(low, last + 1))
        if k < low.size and low[k] < i:  # the signal fell below thr - hys since the last pulse
            frac = (thr - x[i - 1]) / (x[i] - x[i - 1])
            times.append((i - 1 + frac) / fs_hz)
            last = i
    return np.asarray(times, dtype=np.float64)


def check_pulses(times_s: np.ndarray, *, max_jump: float = MAX_PULSE_JUMP, where: str = "a window") -> np.ndarray:
    """``times_s`` (increasing, finite) with at least 2 pulses and no interval ratio beyond
    ``max_jump``; else a ``ValueError`` naming ``where`` (file and window)."""
    t = np.asarray(times_s, dtype=np.float64).reshape(-1)
    if t.size < 2:
        raise ValueError(f"{where}: the tachometer channel has {t.size} pulse(s) in and around it; the "
                         "TSA needs at least 2 (a longer window, or check the pulse threshold and "
                         "--pulses-per-rev)")
    d = np.diff(t)
    if not (np.isfinite(t).all() and (d > 0).all()):
        raise ValueError(f"{where}: tachometer pulse times must be finite and increasing")
    if d.size >= 2:
        ratio = np.maximum(d[1:] / d[:-1], d[:-1] / d[1:])
        i = int(np.argmax(ratio))
        if ratio[i] > max_jump:
            raise ValueError(
                f"{where}: tachometer pulse interval {i + 1} is {d[i + 1]:.6g} s after {d[i]:.6g} s "
                f"(ratio {ratio[i]:.3g} > {max_jump:g}): a lost or spurious pulse; check the pulse "
                "threshold and --pulses-per-rev")
    return t


def window_pulses(pulse_times_s: np.ndarray, starts_s: np.ndarray, duration_s: float) -> list[np.ndarray]:
    """Per segment ``[start, start + duration)``: the pulse times inside it and the last one
    before and the first one after it (where there is one), in s from the segment's start."""
    t = np.asarray(pulse_times_s, dtype=float)
    out = []
    for start in np.asarray(starts_s, dtype=float):
        lo = max(int(np.searchsorted(t, start, side="left")) - 1, 0)
        hi = min(int(np.searchsorted(t, start + duration_s, side="left")) + 1, t.size)
        out.append(t[lo:hi] - start)
    return out


def pulse_speed_hz(times_s: np.ndarray, pulses_per_rev: int = 1) -> float:
    """Mean shaft speed (Hz) over the pulses: ``(P - 1) / (pulses_per_rev (t_last - t_first))``."""
    t = np.asarray(times_s, dtype=np.float64)
    return float((t.size - 1) / (pulses_per_rev * (t[-1] - t[0])))
