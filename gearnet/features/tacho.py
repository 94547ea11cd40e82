"""Tachometer pulses: from a pulse channel to pulse times, their checks, and the TSA they drive.

A tachometer (or an encoder's once-per-revolution index) gives the times at which the shaft
passes its marks; the angle between two pulses is ``2 pi / pulses_per_rev``.  The field's own
TSA uses them (MATLAB ``tsa(x, fs, tPulse)``): each revolution is resampled between its
pulses, so the speed may change from one revolution to the next.

- :func:`pulses_from_signal`, :func:`check_pulses` (from :mod:`gearnet.utils.pulses`) -- pulse
  times of a recorded pulse channel, and their checks (at least two pulses; no interval jumping
  by more than :data:`MAX_PULSE_JUMP`); the errors name the file and window.
- :func:`pulse_angle_positions` -- the sample positions of a window at equally spaced shaft
  angles from its pulses: the angle is piecewise linear in time between pulses (constant speed
  within each pulse interval, as MATLAB's ``tsa``), extended past the first and last pulse at
  their interval's speed; ``R`` whole revolutions from the window's first sample.
- :func:`resample_at_positions` -- batched band-limited interpolation of windows at arbitrary
  positions (the 16-tap Kaiser-windowed sinc of :func:`~gearnet.features.angle.resample_to_angle`,
  so that pulses of a constant speed give the stored-speed TSA exactly).

Pulse times are in seconds from the window's first sample; the store keeps, per segment, the
pulses in it and the nearest one on either side (docs/store.md, "Tachometer").
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch

from gearnet.features.angle import SINC_HALF_TAPS, sinc_weights
from gearnet.utils.pulses import MAX_PULSE_JUMP, check_pulses, pulse_speed_hz, pulses_from_signal

__all__ = ["MAX_PULSE_JUMP", "check_pulses", "pulse_speed_hz", "pulses_from_signal", "window_revolutions",
           "pulse_angle_positions", "resample_at_positions", "pulse_tsa", "shaft_angle"]

_SLACK = 1e-9
_GATHER_ELEMENTS = 1 << 23  # elements of one interpolation gather (x 8 bytes)


def shaft_angle(times: np.ndarray, per: float, t: np.ndarray) -> np.ndarray:
    """Shaft angle at times ``t`` from tachometer pulses: piecewise linear through the pulses and
    extended at the end intervals' speeds.

    Parameters
    ----------
    times : numpy.ndarray
        Pulse times [s], increasing, at least 2.
    per : float
        Shaft angle between two pulses [rad] (``2 pi / pulses_per_rev``).
    t : numpy.ndarray
        Times to read the angle at [s].

    Returns
    -------
    numpy.ndarray
        Shaft angle [rad] at ``t``, 0 at the first pulse.

    Examples
    --------
    >>> import numpy as np
    >>> shaft_angle(np.array([0.1, 0.2, 0.3]), 2 * np.pi, np.array([0.0, 0.15, 0.35])) / np.pi
    array([-2.,  1.,  5.])
    """
    phi = per * np.arange(times.size)
    out = np.interp(t, times, phi)
    lo, hi = t < times[0], t > times[-1]
    out[lo] = (t[lo] - times[0]) * per / (times[1] - times[0])
    out[hi] = phi[-1] + (t[hi] - times[-1]) * per / (times[-1] - times[-2])
    return out


def _time(times: np.ndarray, per: float, phi: np.ndarray) -> np.ndarray:
    """Inverse of :func:`shaft_angle`: times (s) at shaft angles ``phi``."""
    ang = per * np.arange(times.size)
    out = np.interp(phi, ang, times)
    lo, hi = phi < 0.0, phi > ang[-1]
    out[lo] = times[0] + phi[lo] * (times[1] - times[0]) / per
    out[hi] = times[-1] + (phi[hi] - ang[-1]) * (times[-1] - times[-2]) / per
    return out


def window_revolutions(times_s: np.ndarray, n_samples: int, fs_hz: float, pulses_per_rev: int = 1) -> int:
    """Whole revolutions between the window's first sample and ``n_samples / fs_hz`` (as
    :func:`~gearnet.features.angle.revolutions_in_window` does with a constant speed)."""
    t = np.asarray(times_s, dtype=np.float64)
    span = shaft_angle(t, 2 * math.pi / pulses_per_rev, np.array([0.0, n_samples / fs_hz]))
    return int(math.floor((span[1] - span[0]) / (2 * math.pi) + _SLACK))


def pulse_angle_positions(times_s: np.ndarray, fs_hz: float, pulses_per_rev: int, samples_per_rev: int,
                          n_revs: int) -> np.ndarray:
    """Sample positions (fractional, from the window's first sample) of ``n_revs`` revolutions
    at ``samples_per_rev`` equally spaced angles, starting at the angle of the first sample."""
    t = np.asarray(times_s, dtype=np.float64)
    per = 2 * math.pi / pulses_per_rev
    phi0 = shaft_angle(t, per, np.array([0.0]))[0]
    phi = phi0 + 2 * math.pi * np.arange(int(n_revs) * int(samples_per_rev)) / samples_per_rev
    return _time(t, per, phi) * fs_hz


def resample_at_positions(x: torch.Tensor, positions: torch.Tensor) -> torch.Tensor:
    """``x [B, C, N]`` at fractional sample ``positions [B, M]`` -> ``[B, C, M]``: the Kaiser
    sinc kernel of :func:`~gearnet.features.angle.resample_to_angle` (16 taps, unit DC gain,
    window mirrored at its ends, positions clamped to ``[0, N - 1]``), in chunks of windows."""
    a = SINC_HALF_TAPS
    b, ch, n = x.shape
    m = positions.shape[-1]
    out = torch.empty(b, ch, m, dtype=x.dtype, device=x.device)
    step = max(1, _GATHER_ELEMENTS // max(1, ch * m * 2 * a))
    taps = torch.arange(-a + 1, a + 1, dtype=torch.float64, device=x.device)
    for s in range(0, b, step):
        pos = positions[s : s + step].to(torch.float64).clamp(0.0, n - 1.0)
        base = pos.floor()
        w = sinc_weights(pos[..., None] - (base[..., None] + taps))
        w = (w / w.sum(-1, keepdim=True)).to(x.dtype)  # [b, M, 2a]
        idx = base.to(torch.int64)[..., None] + torch.arange(1, 2 * a + 1, device=x.device)
        xs = x[s : s + step]
        bb = xs.shape[0]
        padded = torch.nn.functional.pad(xs.reshape(-1, 1, n), (a, a), mode="reflect").reshape(bb, ch, n + 2 * a)
        g = padded.gather(2, idx.reshape(bb, 1, m * 2 * a).expand(bb, ch, m * 2 * a)).reshape(bb, ch, m, 2 * a)
        out[s : s + step] = (g * w[:, None]).sum(-1)
    return out


def pulse_tsa(x: torch.Tensor, fs_hz: float, pulses: Sequence[np.ndarray], pulses_per_rev: int,
              samples_per_rev: int, n_revs: int) -> torch.Tensor:
    """TSA of windows ``x [B, C, N]`` over ``n_revs`` revolutions located by each window's
    ``pulses`` -> ``[B, C, samples_per_rev]``."""
    pos = np.stack([pulse_angle_positions(p, fs_hz, pulses_per_rev, samples_per_rev, n_revs) for p in pulses])
    xa = resample_at_positions(x, torch.from_numpy(pos).to(x.device))
    b, c, _ = xa.shape
    return xa.reshape(b, c, int(n_revs), int(samples_per_rev)).mean(2)
