"""A recording's tachometer channel: taken out of the signals, turned into pulses per window.

``gearnet import --tacho-column NAME`` and ``gearnet predict --tacho-column NAME``: the column
``NAME`` (a name, or a 0-based index) of every recording is a pulse channel (a once-per-revolution
mark, or ``--pulses-per-rev N`` evenly spaced marks, of the shaft that carries the monitored
gear).  It is not a vibration channel: it is removed from the signals, its pulses are found by a
threshold crossing (:func:`gearnet.utils.pulses.pulses_from_signal`; threshold default midway
between the channel's 1st and 99th percentiles), and each window keeps its pulses and the nearest
one on either side (s from the window's first sample), checked: fewer than two, or an interval
that jumps by more than the stated ratio (``--max-pulse-jump``, default 1.5) against its
neighbour, is an error naming the file and the window.  A channel that is no pulse train (a
vibration channel named by mistake) is refused first: a tachometer's samples sit near its two
levels (:func:`level_share`: 99.8 % for the PHM 2009 tachometer, about 60 % even for a sine-like
magnetic pickup), a vibration channel's do not (11 % for a PHM 2009 accelerometer, 16 % for
Gaussian noise); below :data:`MIN_LEVEL_SHARE` the file is refused, naming it and the share.
"""

from __future__ import annotations

import numpy as np

from gearnet.utils.pulses import MAX_PULSE_JUMP, check_pulses, pulses_from_signal, window_pulses

__all__ = ["MIN_LEVEL_SHARE", "MESH_LINE_RATIO", "level_share", "pulses_per_rev_from_spectrum", "tacho_index",
           "window_tacho_pulses"]

#: The least share of a tachometer channel's samples near its two levels.
MIN_LEVEL_SHARE = 0.5

#: How much stronger (magnitude) the mesh line of another pulses-per-revolution count must be to be
#: reported (20 dB; a gearbox's other lines reach 4 x at the wrong counts, see
#: :func:`pulses_per_rev_from_spectrum`).
MESH_LINE_RATIO = 10.0


def level_share(x: np.ndarray) -> float:
    """The share of the samples of ``x`` within 20 % of its spread (1st to 99th percentile) of
    either end: near 1 for a pulse train, ``2 arccos(0.6) / pi = 0.59`` for a sine, 0.16 for
    Gaussian noise.

    Examples
    --------
    >>> t = np.arange(10_000) / 10_000
    >>> round(level_share((np.mod(10 * t, 1.0) < 0.3).astype(float)), 2)
    1.0
    >>> round(level_share(np.sin(2 * np.pi * 10 * t)), 2)
    0.6
    """
    x = np.asarray(x, dtype=np.float64).reshape(-1)
    lo, hi = np.percentile(x, [1.0, 99.0])
    band = 0.2 * (hi - lo)
    return float(np.mean((x <= lo + band) | (x >= hi - band)))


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
    share = level_share(x)
    if share < MIN_LEVEL_SHARE:
        raise ValueError(f"{path}: the tachometer channel is no pulse train: {100 * share:.0f} % of its samples lie "
                         f"near its two levels, a tachometer has more than {100 * MIN_LEVEL_SHARE:.0f} % there (a "
                         "vibration channel named as --tacho-column?)")
    pulses = pulses_from_signal(x, fs_hz, threshold=threshold)
    out = window_pulses(pulses, np.asarray(starts) / fs_hz, segment_samples / fs_hz)
    for k, (s, p) in enumerate(zip(starts, out, strict=True)):
        check_pulses(p, max_jump=max_jump,
                     where=f"{path}: window {k} (samples {int(s)}..{int(s) + segment_samples - 1})")
    return out



def pulses_per_rev_from_spectrum(windows: np.ndarray, fs_hz: float, teeth: int, pulse_hz: float,
                                 pulses_per_rev: int, max_pulses_per_rev: int = 8) -> tuple[int, float]:
    """The pulses per revolution that put the gear's mesh line where the vibration has it.

    A tachometer read with the wrong pulses per revolution ``P`` (true ``J``) gives the speed
    ``pulse_hz = J / P x`` the true one; the mesh line stays at ``teeth x`` the true speed.  Each
    ``J = 1 .. max_pulses_per_rev`` predicts the line at ``teeth x pulse_hz x P / J``; the one
    whose line is strongest wins (the first mesh harmonic only: a comb of harmonics also scores
    the subharmonics of the speed).

    Parameters
    ----------
    windows : numpy.ndarray
        ``[n, samples]`` windows of one vibration channel (their Hann-windowed magnitude spectra
        averaged).
    fs_hz : float
        The sampling rate [Hz].
    teeth : int
        The teeth of the gear on the tachometer's shaft.
    pulse_hz : float
        The speed the pulses give at ``pulses_per_rev`` [Hz].
    pulses_per_rev : int
        The pulses per revolution assumed.
    max_pulses_per_rev : int
        The largest count tried.

    Returns
    -------
    (int, float)
        The best count and how much stronger its line is than the assumed count's (1.0 where the
        assumed count is the best, or no other count's line lies below Nyquist).

    Examples
    --------
    >>> t = np.arange(4096) / 4096.0
    >>> x = np.sin(2 * np.pi * 19 * 20 * t)[None]  # a 19-tooth mesh at a 20 Hz shaft
    >>> pulses_per_rev_from_spectrum(x, 4096.0, 19, 40.0, 1)[0]  # pulses at 2 per revolution read as 1
    2
    """
    a = np.atleast_2d(np.asarray(windows, dtype=np.float64))
    n = a.shape[1]
    spec = np.abs(np.fft.rfft((a - a.mean(axis=1, keepdims=True)) * np.hanning(n), axis=1)).mean(axis=0)
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    half = max(0.02, 1.5 * fs_hz / n / max(teeth * pulse_hz, 1e-12))  # the line's band: +-2 %, at least 1.5 bins

    def line(j: int) -> float | None:
        mesh = teeth * pulse_hz * pulses_per_rev / j
        if mesh * (1 + half) >= fs_hz / 2.0:
            return None
        band = (f >= mesh * (1 - half)) & (f <= mesh * (1 + half))
        return float(spec[band].max()) if band.any() else None

    own = line(int(pulses_per_rev))
    lines = {j: v for j in range(1, int(max_pulses_per_rev) + 1) if (v := line(j)) is not None}
    if own is None or not lines or own <= 0:
        return int(pulses_per_rev), 1.0
    best = max(lines, key=lines.get)
    return (int(pulses_per_rev), 1.0) if best == pulses_per_rev else (int(best), lines[best] / own)
