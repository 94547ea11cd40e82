"""A recording's tachometer channel: taken out of the signals, turned into pulses per window.

``gearnet import --tacho-column NAME`` and ``gearnet predict --tacho-column NAME``: the column
``NAME`` (a name, or a 0-based index) of every recording is a pulse channel (a once-per-revolution
mark, or ``--pulses-per-rev N`` evenly spaced marks, of the shaft that carries the monitored
gear).  It is not a vibration channel: it is removed from the signals, its pulses are found by a
threshold crossing (:func:`gearnet.utils.pulses.pulses_from_signal`; threshold default midway
between the channel's 1st and 99th percentiles), and each window keeps its pulses and the nearest
one on either side (s from the window's first sample), checked: fewer than two, or an interval
that jumps by more than the stated ratio (``--max-pulse-jump``, default 1.5) against its
neighbour, is an error naming the file and the window.
"""

from __future__ import annotations

import numpy as np

from gearnet.utils.pulses import MAX_PULSE_JUMP, check_pulses, pulses_from_signal, window_pulses

__all__ = ["tacho_index", "window_tacho_pulses"]


def tacho_index(names: list[str], tacho_column, path) -> int:
    """Column index of the tachometer channel ``tacho_column`` (name, or 0-based index)."""
    if isinstance(tacho_column, str) and tacho_column in names:
        return names.index(tacho_column)
    if isinstance(tacho_column, (int, np.integer)) or (isinstance(tacho_column, str) and tacho_column.isdigit()):
        i = int(tacho_column)
        if 0 <= i < len(names):
            return i
    raise ValueError(f"{path}: no tachometer column {tacho_column!r}; the file has {len(names)} columns "
                     f"{names} (--tacho-column takes a name or a 0-based index)")


def window_tacho_pulses(tacho: np.ndarray, fs_hz: float, starts: np.ndarray, segment_samples: int, path, *,
                        threshold: float | None = None, max_jump: float = MAX_PULSE_JUMP) -> list[np.ndarray]:
    """Per window ``[start, start + segment_samples)``: the tachometer pulses in and around it
    (s from its first sample), each window checked (module docstring)."""
    x = np.asarray(tacho, dtype=np.float64).reshape(-1)
    if np.ptp(x) == 0.0:
        raise ValueError(f"{path}: the tachometer channel is constant: no pulses to find")
    pulses = pulses_from_signal(x, fs_hz, threshold=threshold)
    out = window_pulses(pulses, np.asarray(starts) / fs_hz, segment_samples / fs_hz)
    for k, (s, p) in enumerate(zip(starts, out, strict=True)):
        check_pulses(p, max_jump=max_jump,
                     where=f"{path}: window {k} (samples {int(s)}..{int(s) + segment_samples - 1})")
    return out
