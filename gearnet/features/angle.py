"""Angle-domain processing: resampling to the shaft angle, time-synchronous average, speed estimate.

All functions are batched torch code over windows ``x [batch, channels, samples]`` (float64).

- :func:`revolutions_in_window` -- how many whole shaft revolutions a window holds.
- :func:`check_revolutions` -- refuse windows with fewer revolutions than the metrics need,
  naming that number and the window length it takes.
- :func:`resample_to_angle` -- the first ``n_revs`` whole revolutions of each window, sampled at
  ``samples_per_rev`` equally spaced shaft angles (linear interpolation in time; the shaft speed
  is taken constant within a window, one value per window).
- :func:`synchronous_average` -- the time-synchronous average (TSA): the mean over those
  revolutions, ``[batch, channels, samples_per_rev]``.  Everything not synchronous with the shaft
  (noise, the other gear's orders when the tooth counts are coprime) falls by ``1/sqrt(n_revs)``.
- :func:`estimate_shaft_hz` -- the shaft speed from the spectrum when no speed is known: the
  candidate speed whose mesh harmonics ``h * teeth * f`` collect the most spectral magnitude.

Sources: McFadden (1987) and Zakrajsek, Townsend & Decker, NASA TM-105950 (1993) for the TSA;
the harmonic-sum speed estimate is the classic harmonic-sum pitch detector (Hermes 1988) applied
to the mesh harmonics.  See ``docs/features.md``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import torch

__all__ = [
    "revolutions_in_window", "samples_needed", "check_revolutions", "SINC_HALF_TAPS", "KAISER_BETA",
    "sinc_weights", "resample_to_angle", "synchronous_average", "estimate_shaft_hz",
]

#: Small slack so that a window of exactly ``n`` revolutions (up to float rounding) counts as ``n``.
_REV_SLACK = 1e-9


def revolutions_in_window(n_samples: int, fs_hz: float, shaft_hz: float | np.ndarray) -> np.ndarray | int:
    """Whole shaft revolutions in a window of ``n_samples`` at ``fs_hz`` and shaft speed ``shaft_hz``."""
    revs = np.floor(np.asarray(n_samples * np.asarray(shaft_hz, dtype=np.float64) / float(fs_hz)) + _REV_SLACK)
    return revs.astype(np.int64) if revs.ndim else int(revs)


def samples_needed(n_revs: int, fs_hz: float, shaft_hz: float) -> int:
    """Smallest window length (samples) holding ``n_revs`` whole revolutions."""
    return int(math.ceil(n_revs * float(fs_hz) / float(shaft_hz) - _REV_SLACK))


def check_revolutions(n_samples: int, fs_hz: float, shaft_hz, min_revolutions: int, *,
                      what: str = "the gear metrics") -> int:
    """The number of whole revolutions every window holds (the smallest over ``shaft_hz``).

    Raises ``ValueError`` naming ``min_revolutions`` and the window length needed when a window
    holds fewer."""
    hz = np.atleast_1d(np.asarray(shaft_hz, dtype=np.float64))
    if hz.size == 0:
        raise ValueError("shaft_hz is empty")
    if not np.isfinite(hz).all() or (hz <= 0).any():
        bad = hz[~(np.isfinite(hz) & (hz > 0))][0]
        raise ValueError(f"shaft speed must be a positive finite number of Hz, got {bad!r}")
    if not (fs_hz > 0 and math.isfinite(fs_hz)):
        raise ValueError(f"fs_hz must be a positive finite number of Hz, got {fs_hz!r}")
    slowest = float(hz.min())
    revs = revolutions_in_window(n_samples, fs_hz, slowest)
    if revs < min_revolutions:
        need = samples_needed(min_revolutions, fs_hz, slowest)
        raise ValueError(
            f"a window of {n_samples} samples at {fs_hz:g} Hz holds {n_samples * slowest / fs_hz:.3g} "
            f"revolutions of the {slowest:g} Hz shaft; {what} need at least {min_revolutions} whole "
            f"revolutions ({need} samples, {need / fs_hz:.4g} s): use longer windows (data.segment_s, "
            f"data.window_samples) or lower features.gear.min_revolutions"
        )
    return int(revs)


#: Half length of the interpolation kernel (taps per side) and its Kaiser window shape.
SINC_HALF_TAPS = 8
KAISER_BETA = 8.0


def sinc_weights(d: torch.Tensor) -> torch.Tensor:
    """Kaiser-windowed sinc kernel at offsets ``d`` (samples), zero for ``|d| >= SINC_HALF_TAPS``."""
    a = float(SINC_HALF_TAPS)
    arg = (1.0 - (d / a) ** 2).clamp(min=0.0).sqrt()
    w = torch.sinc(d) * torch.special.i0(KAISER_BETA * arg) / float(np.i0(KAISER_BETA))
    return torch.where(d.abs() < a, w, torch.zeros_like(w))


def resample_to_angle(
    x: torch.Tensor, fs_hz: float, shaft_hz: torch.Tensor | float, samples_per_rev: int, n_revs: int,
    *, operators: dict | None = None,
) -> torch.Tensor:
    """``x [B, C, N]`` -> ``[B, C, n_revs * samples_per_rev]`` at equally spaced shaft angles.

    Sample ``k`` of the output is ``x`` at time ``k / (samples_per_rev * shaft_hz[b])`` (angle
    ``2 pi k / samples_per_rev`` from the window's first sample), band-limited interpolation with
    a 16-tap Kaiser-windowed sinc (beta = 8; error <= 2e-4 of the amplitude up to 0.3 fs, 0.15 % at
    0.35 fs; the simulated signals are anti-aliased to fs / 2.56 = 0.39 fs), its weights
    normalised to sum 1 (unit DC gain).  The window is
    mirrored at its ends for the kernel (the first and last 8 samples are approximate).  A linear
    interpolation would be wrong by 18 % of the amplitude at 0.2 fs, which the residual and
    difference signals would read as damage.  ``shaft_hz`` is one speed for all windows or one
    per window.  ``operators``: an optional dict the caller owns, reused across calls to keep the
    sparse interpolation operator of each (length, rate, speed, grid) instead of rebuilding it."""
    if x.ndim != 3:
        raise ValueError(f"x must have shape [batch, channels, samples], got {tuple(x.shape)}")
    b, ch, n = x.shape
    a = SINC_HALF_TAPS
    if n <= a:
        raise ValueError(f"windows need more than {a} samples to resample, got {n}")
    m = int(n_revs) * int(samples_per_rev)
    if not torch.is_tensor(shaft_hz) and np.ndim(shaft_hz) == 0:
        # one Python speed: no tensor op depends on the batch size (traceable for export)
        speeds = torch.tensor([float(shaft_hz)], dtype=torch.float64, device=x.device)
        which = None
    else:
        hz = torch.as_tensor(shaft_hz, dtype=torch.float64, device=x.device).reshape(-1)
        if hz.numel() == 1:
            hz = hz.expand(b)
        if hz.numel() != b:
            raise ValueError(f"shaft_hz must be one value or one per window ({b}), got {hz.numel()}")
        # kernels per distinct speed only (windows of one run or one recording share theirs)
        speeds, which = torch.unique(hz, return_inverse=True)
    out = None
    for s_i in range(speeds.numel()):
        key = (n, float(fs_hz), float(speeds[s_i]), int(samples_per_rev), m, x.dtype, str(x.device))
        op = None if operators is None or torch.jit.is_tracing() else operators.get(key)
        if op is None:
            op = _interpolation_operator(n, float(fs_hz), speeds[s_i], int(samples_per_rev), m, x.dtype)
            if operators is not None and not torch.jit.is_tracing():
                operators[key] = op
        if which is None or speeds.numel() == 1:
            return _apply_operator(op, x, m)
        if out is None:
            out = torch.empty(b, ch, m, dtype=x.dtype, device=x.device)
        sel = (which == s_i).nonzero().reshape(-1)
        out[sel] = _apply_operator(op, x[sel], m)
    return out


def _interpolation_operator(n: int, fs_hz: float, speed: torch.Tensor, samples_per_rev: int, m: int,
                            dtype) -> torch.Tensor:
    """Sparse CSR ``[m, n + 2a]``: row ``k`` holds the 2a kernel weights of output sample ``k`` over
    the window padded by ``a`` mirrored samples at each end (unit DC gain)."""
    a = SINC_HALF_TAPS
    device = speed.device
    k = torch.arange(m, dtype=torch.float64, device=device)
    pos = (k * (fs_hz / (samples_per_rev * speed))).clamp(0.0, n - 1.0)  # sample positions
    base = pos.floor()
    taps = torch.arange(-a + 1, a + 1, dtype=torch.float64, device=device)  # 2a taps
    w = sinc_weights(pos[:, None] - (base[:, None] + taps))  # [m, 2a]
    w = (w / w.sum(-1, keepdim=True)).to(dtype)
    cols = (base.to(torch.int64)[:, None] + torch.arange(1, 2 * a + 1, device=device)).reshape(-1)
    crow = torch.arange(0, 2 * a * m + 1, 2 * a, device=device)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Sparse CSR tensor support is in beta")
        return torch.sparse_csr_tensor(crow, cols, w.reshape(-1), (m, n + 2 * a), check_invariants=False)


def _apply_operator(op: torch.Tensor, x: torch.Tensor, m: int) -> torch.Tensor:
    a = SINC_HALF_TAPS
    b, ch, n = x.shape
    padded = torch.nn.functional.pad(x.reshape(-1, 1, n), (a, a), mode="reflect").reshape(-1, n + 2 * a)
    return (op @ padded.T.contiguous()).T.reshape(b, ch, m)


def synchronous_average(x_angle: torch.Tensor, samples_per_rev: int) -> torch.Tensor:
    """TSA of angle-domain signals ``[B, C, R * samples_per_rev]`` -> ``[B, C, samples_per_rev]``."""
    b, c, m = x_angle.shape
    if m % int(samples_per_rev):
        raise ValueError(f"{m} angle samples are not a whole number of revolutions of {samples_per_rev}")
    return x_angle.reshape(b, c, m // int(samples_per_rev), int(samples_per_rev)).mean(2)


def estimate_shaft_hz(
    x: np.ndarray | torch.Tensor,
    fs_hz: float,
    teeth: int,
    *,
    min_hz: float,
    max_hz: float,
    n_harmonics: int = 3,
    step_rel: float = 1e-3,
) -> float:
    """Shaft speed (Hz) of a recording from its spectrum (no tachometer).

    Parameters
    ----------
    x : signal ``[samples]`` or ``[samples, channels]`` / ``[channels, samples]`` is not guessed:
        pass one channel, ``[samples]``, or windows ``[n, samples]`` whose spectra are averaged.
    fs_hz : sampling rate.
    teeth : tooth count of the gear on that shaft (the mesh frequency is ``teeth * f``).
    min_hz, max_hz : search range of the shaft speed (a range narrower than a factor 2 avoids
        the octave ambiguity of every harmonic-sum estimator).
    n_harmonics : mesh harmonics summed per candidate.
    step_rel : relative spacing of the candidate grid (refined by a parabola through the best
        candidate and its neighbours).

    Method: the Hann-windowed magnitude spectrum ``|X(f)|`` (averaged over the rows), and for each
    candidate speed ``f`` on a geometric grid the score ``sum_{h=1..H} |X(h * teeth * f)|``
    (linear interpolation between bins); the best score wins.  Harmonics above Nyquist are left
    out.  Accurate to about ``fs / (N * teeth)`` Hz for a window of ``N`` samples.
    """
    a = np.asarray(x.detach().cpu().numpy() if torch.is_tensor(x) else x, dtype=np.float64)
    if a.ndim == 1:
        a = a[None]
    if a.ndim != 2 or a.shape[1] < 16:
        raise ValueError("estimate_shaft_hz needs a signal [samples] or windows [n, samples] with >= 16 samples, "
                         f"got shape {a.shape}")
    if not (0 < min_hz < max_hz):
        raise ValueError(f"need 0 < min_hz < max_hz, got min_hz={min_hz!r}, max_hz={max_hz!r}")
    if teeth < 1:
        raise ValueError(f"teeth must be >= 1, got {teeth!r}")
    n = a.shape[1]
    win = np.hanning(n)
    spec = np.abs(np.fft.rfft((a - a.mean(1, keepdims=True)) * win, axis=1)).mean(0)
    df = fs_hz / n
    nyq = fs_hz / 2.0
    if teeth * min_hz >= nyq:
        raise ValueError(f"the mesh frequency {teeth} x {min_hz:g} Hz is above Nyquist ({nyq:g} Hz)")
    n_grid = int(math.ceil(math.log(max_hz / min_hz) / math.log1p(step_rel))) + 1
    grid = min_hz * np.exp(np.linspace(0.0, math.log(max_hz / min_hz), n_grid))

    def score(f):
        f = np.atleast_1d(f)
        total = np.zeros(f.shape)
        for h in range(1, n_harmonics + 1):
            fh = h * teeth * f
            ok = fh < nyq
            total[ok] += np.interp(fh[ok] / df, np.arange(spec.size), spec)
        return total

    s = score(grid)
    i = int(np.argmax(s))
    if 0 < i < grid.size - 1:
        y0, y1, y2 = s[i - 1], s[i], s[i + 1]
        den = y0 - 2 * y1 + y2
        shift = 0.5 * (y0 - y2) / den if den < 0 else 0.0
        return float(grid[i] * (1.0 + step_rel) ** float(np.clip(shift, -0.5, 0.5)))
    return float(grid[i])
