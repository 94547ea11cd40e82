"""A gearbox's twin calibrated from its healthy recordings (``gearnet twin calibrate``).

From recordings of a healthy gearbox (the usual case in industry: no faulty data), the settings
of a simulated dataset of the same gearbox (docs/physics.md, "Twin of a real rig"):

1. **Speed and mesh order** (:func:`estimate_speed`): the shaft period in samples, as the
   fundamental of the recording's tonal comb: every candidate ``f0 = f_peak / k`` of the
   strongest tonal peaks is scored by the share of its harmonics ``h f0`` (``h <= 100``) that are
   lines (more than 6 dB above the local median of the spectrum), and the lowest ``f0`` within
   0.9 of the best score is kept (a subharmonic misses most of its harmonics, a harmonic scores
   the same as the fundamental); ``f0`` is then refined by a least-squares fit of its strongest
   harmonics' peak frequencies.  With the shaft's speed (``--shaft-hz``) the period gives the
   sampling rate, with the rate (``--fs-hz``) the speed.  The **mesh order** ``z`` is the largest
   order ``>= 8`` whose shaft lines below it stand, on average, at least 0.8 as high above the
   floor as the best order's; the mate's teeth from the signal's repeat in revolutions (the
   hunting period ``z2 / gcd(z, z2)``, :func:`repeat_revolutions`) and the line of its shaft.
2. **Transfer-path envelope** (:func:`fit_envelope`): per channel, ``n_modes`` housing modes
   whose summed power response ``sum_k A_k w^4 / ((w_k^2 - w^2)^2 + (2 z_k w_k w)^2)`` fits the
   log of the Welch spectrum (``scipy.optimize.least_squares``), started from its largest peaks.
3. **Background spectrum and levels**: the RMS of the shaft-order lines of both shafts (orders
   up to ``z / 4`` of the monitored shaft, up to 3 of the mate's), the mesh-harmonic share and
   the kurtosis of each channel (:mod:`gearnet.physics.healthy_stats`); the simulated gear
   signal's level and the broadband level then follow by :func:`solve_levels`.

:func:`calibrate` does it all and returns a ``data`` config that ``gearnet simulate --config``
takes (on top of ``data=spectraquest_twin``'s defaults).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.ndimage
import scipy.optimize

__all__ = ["SpeedEstimate", "estimate_speed", "repeat_revolutions", "mate_from_repeat",
           "fit_envelope", "line_levels", "solve_levels"]

LINE_DB = 6.0          # a harmonic counts as a line this far above its local median
N_HARMONICS = 100      # harmonics scored per candidate fundamental
MIN_MESH_ORDER = 8
MESH_HARMONICS = 4     # harmonics that define the mesh comb (all inside fs / 2.56)
TEETH_SHARE = 0.8      # z: the largest whose shaft lines reach this share of the best mean dB
WELCH_SAMPLES = 8192   # segment of the comb search


@dataclass(frozen=True)
class SpeedEstimate:
    """``period_samples`` (of the monitored shaft), ``mesh_order`` (its teeth), ``mate_teeth``
    (None when no line of the other shaft is found), ``score`` (share of the first harmonics that
    are lines), ``harmonics_used`` (in the refinement)."""

    period_samples: float
    mesh_order: int
    mate_teeth: int | None
    score: float
    harmonics_used: int


def _power_spectrum(x: np.ndarray, pad: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Channel-summed Hann power spectrum, each channel normalised to unit total power, zero
    padded ``pad`` x: ``(f [cycles/sample], P)``."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    x = x - x.mean(axis=-1, keepdims=True)
    n = x.shape[-1]
    nfft = pad * n
    spec = np.abs(np.fft.rfft(x * np.hanning(n), nfft, axis=-1)) ** 2
    spec /= spec.sum(axis=-1, keepdims=True)
    return np.fft.rfftfreq(nfft), spec.sum(axis=0)


def _welch_spectrum(x: np.ndarray, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """Channel-summed Welch spectrum (Hann, half overlap), each channel normalised to unit
    total power: ``(f [cycles/sample], P)``."""
    import scipy.signal

    f, p = scipy.signal.welch(x - x.mean(axis=-1, keepdims=True), fs=1.0, nperseg=nperseg, axis=-1)
    p = p / p.sum(axis=-1, keepdims=True)
    return f, p.sum(axis=0)


def _tonality(p: np.ndarray, width_bins: int, peak_bins: int) -> np.ndarray:
    """``max over +-peak_bins`` of ``P / running median over width_bins`` (dB)."""
    floor = scipy.ndimage.median_filter(p, size=width_bins, mode="nearest")
    t = 10.0 * np.log10(np.maximum(p, 1e-300) / np.maximum(floor, 1e-300))
    return scipy.ndimage.maximum_filter(t, size=2 * peak_bins + 1, mode="nearest")


def _peak_frequency(f: np.ndarray, p: np.ndarray, f_guess: float, tol: float) -> tuple[float, float]:
    """Frequency and power of the largest bin within ``f_guess +- tol``, refined by a parabola
    through the log of it and its neighbours."""
    lo, hi = np.searchsorted(f, [f_guess - tol, f_guess + tol])
    lo, hi = max(lo, 1), min(hi, f.size - 1)
    if hi <= lo:
        return f_guess, 0.0
    i = lo + int(np.argmax(p[lo:hi]))
    i = min(max(i, 1), f.size - 2)
    a, b, c = np.log(np.maximum(p[i - 1:i + 2], 1e-300))
    d = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) < 0 else 0.0
    return float(f[i] + d * (f[1] - f[0])), float(p[i])


def estimate_speed(x: np.ndarray, mesh_order: int | None = None,
                   max_order: int = 400) -> SpeedEstimate:
    """Shaft period (samples), mesh order and mate of a recording ``x [C, N]`` (module docstring).

    ``mesh_order``: the monitored gear's teeth when known (skips that search); ``max_order``:
    the largest mesh order searched."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    # the comb searches on a Welch spectrum (segments short enough that a drifting speed keeps
    # its lines sharp), the refinement on the whole record
    f, p = _welch_spectrum(x, min(WELCH_SAMPLES, x.shape[-1]))
    df = f[1] - f[0]
    ton = _tonality(p, 41, peak_bins=2)
    top_f = 0.39  # the usable band, cycles per sample
    # 1. the mesh frequency: the comb whose first MESH_HARMONICS harmonics (all in the band)
    #    carry the most line power on average, among the strongest tonal peaks and their
    #    fractions f / k
    peaks = np.flatnonzero((f > 0) & (f < top_f) & (ton > 10.0)
                           & (p >= scipy.ndimage.maximum_filter(p, 9)))
    if peaks.size == 0:
        raise ValueError("no tonal line in the recording: its speed cannot be estimated "
                         "(expected a gear mesh or shaft lines at least 10 dB above the floor)")
    pm = scipy.ndimage.maximum_filter(p, size=5, mode="nearest")
    cands = np.concatenate([f[peaks[np.argsort(p[peaks])[::-1][:40]]] / k for k in range(1, 7)])
    cands = cands[cands * MESH_HARMONICS < top_f]
    if cands.size == 0:
        raise ValueError(f"no comb with {MESH_HARMONICS} harmonics inside the band fs/2.56: the "
                         f"mesh frequency cannot be told")

    def comb(fm):
        idx = np.round(fm * np.arange(1, MESH_HARMONICS + 1) / df).astype(int)
        return float(np.mean(pm[idx]))

    f_mesh = float(cands[int(np.argmax([comb(c) for c in cands]))])
    # 2. the teeth: the largest z whose shaft harmonics f_mesh k / z (k < MESH_HARMONICS z) are
    #    lines as strongly, on average, as the best z's (a subharmonic of the shaft misses most)
    tmax = np.clip(ton, 0.0, 40.0)
    base = float(np.median(tmax[(f > 0) & (f < top_f)]))  # what a bin without a line reads

    def mean_db(z):
        k = np.arange(1, z)  # the shaft orders below the mesh order
        return float(np.mean(tmax[np.round(f_mesh * k / z / df).astype(int)])) - base

    if mesh_order is None:
        zs = np.arange(MIN_MESH_ORDER, max_order + 1)
        zs = zs[f_mesh / zs > 6 * df]  # resolvable shaft lines
        md = np.array([mean_db(int(z)) for z in zs])
        z = int(zs[md >= TEETH_SHARE * md.max()].max())
    else:
        z = int(mesh_order)
    f0 = f_mesh / z
    sc = float(np.mean(ton[np.round(f0 * np.arange(1, min(N_HARMONICS, int(top_f / f0)) + 1)
                                    / df).astype(int)] > LINE_DB))
    # 3. refine: least squares of the strongest harmonics' peak frequencies on h f0
    f, p = _power_spectrum(x)
    h = np.arange(1, int(top_f / f0) + 1)
    est = [_peak_frequency(f, p, hh * f0, 0.2 * f0) for hh in h]
    pw = np.array([e[1] for e in est])
    keep = np.argsort(pw)[::-1][: max(8, min(40, h.size // 3))]
    hk = h[keep].astype(float)
    fk = np.array([est[i][0] for i in keep])
    wk = np.sqrt(pw[keep])
    f0 = float(np.sum(wk * hk * fk) / np.sum(wk * hk * hk))
    period = 1.0 / f0
    n_rep, _ = repeat_revolutions(x, period)
    return SpeedEstimate(period, z, mate_from_repeat(x, period, z, n_rep), sc, int(keep.size))


def repeat_revolutions(x: np.ndarray, period_samples: float, max_revs: int = 12,
                       samples_per_rev: int = 512) -> tuple[int, np.ndarray]:
    """The signal's repeat in revolutions of the shaft: the smallest ``n <= max_revs`` whose
    ``n``-revolution synchronous average keeps, net of the noise it keeps by chance
    (``n / revolutions``), at least 0.9 of the largest such share.  Returns ``(n, kept [max_revs])``
    (the share for ``n = 1..max_revs``, channels pooled).  Two meshing gears of ``z1`` and ``z2``
    teeth repeat after ``z2 / gcd(z1, z2)`` revolutions of the first (the hunting period)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    x = x - x.mean(axis=-1, keepdims=True)
    revs = int(x.shape[-1] // period_samples) - 1
    pos = np.arange(revs * samples_per_rev) * (period_samples / samples_per_rev)
    xa = np.stack([np.interp(pos, np.arange(x.shape[-1]), c) for c in x])
    total = float(np.sum(xa**2))
    kept = np.zeros(max_revs)
    for n in range(1, max_revs + 1):
        b = revs // n
        blocks = xa[:, : b * n * samples_per_rev].reshape(x.shape[0], b, n * samples_per_rev)
        share = float(np.sum(blocks.mean(axis=1) ** 2) * b) / total
        kept[n - 1] = (share - 1.0 / b) / (1.0 - 1.0 / b)
    n_rep = int(np.flatnonzero(kept >= 0.9 * kept.max())[0]) + 1
    return n_rep, kept


def mate_from_repeat(x: np.ndarray, period_samples: float, z: int, n_rep: int,
                     max_ratio: int = 8) -> int | None:
    """Teeth of the mate: among ``z2`` in ``(z, max_ratio z]`` with ``z2 / gcd(z, z2) = n_rep``,
    the one whose shaft line (order ``z / z2``) stands highest above the spectrum's floor;
    None when the signal repeats every revolution (no hunting period seen)."""
    if n_rep <= 1:
        return None
    f, p = _power_spectrum(x)
    ton = _tonality(p, 41, peak_bins=4)
    df = f[1] - f[0]
    cands = [z2 for z2 in range(z + 1, max_ratio * z + 1) if z2 // math.gcd(z, z2) == n_rep]
    if not cands:
        return None
    f0 = 1.0 / period_samples
    return max(cands, key=lambda z2: ton[int(round(f0 * z / z2 / df))])


# ------------------------------------------------------------------------------------------
# Transfer-path envelope
# ------------------------------------------------------------------------------------------
def _mode_power(f, fk, zk, ak):
    w, wk = 2 * np.pi * f[None, :], 2 * np.pi * np.asarray(fk)[:, None]
    zk = np.asarray(zk)[:, None]
    return np.asarray(ak)[:, None] * w**4 / ((wk * wk - w * w) ** 2 + (2 * zk * wk * w) ** 2)


def fit_envelope(f_hz: np.ndarray, psd: np.ndarray, n_modes: int, band_hz: tuple[float, float],
                 damping_range: tuple[float, float] = (0.005, 0.3)) -> dict[str, list[float]]:
    """Modes ``{freq_hz, damping, amplitude}`` whose summed power response fits ``log psd``
    over ``band_hz`` (module docstring), amplitudes in the PSD's units per (rad/s)^4 ... (the
    level is set later; only the shape matters).  Started from the ``n_modes`` largest peaks of
    the spectrum smoothed over 1/12 octave."""
    f_hz, psd = np.asarray(f_hz, float), np.asarray(psd, float)
    m = (f_hz >= band_hz[0]) & (f_hz <= band_hz[1]) & (psd > 0)
    f, y = f_hz[m], np.log(psd[m])
    if f.size < 4 * n_modes:
        raise ValueError(f"the band {band_hz} Hz holds {f.size} spectral lines: too few for "
                         f"{n_modes} modes")
    sm = scipy.ndimage.uniform_filter1d(y, size=max(3, f.size // 60))
    pk = np.flatnonzero((sm[1:-1] > sm[:-2]) & (sm[1:-1] >= sm[2:])) + 1
    pk = pk[np.argsort(sm[pk])[::-1]][:n_modes]
    while pk.size < n_modes:  # fewer peaks than modes: spread the rest over the band
        pk = np.append(pk, int(f.size * (pk.size + 0.5) / (n_modes + 1)))
    f0 = np.sort(f[pk])
    z0 = np.full(n_modes, 0.05)
    a0 = np.exp(np.interp(f0, f, sm)) * (2 * 0.05) ** 2  # peak of one mode = a / (2 z)^2

    def resid(v):
        fk, zk, la = v[:n_modes], v[n_modes:2 * n_modes], v[2 * n_modes:]
        model = _mode_power(f, fk, zk, np.exp(la)).sum(axis=0)
        return np.log(np.maximum(model, 1e-300)) - y

    lo = np.concatenate([np.full(n_modes, band_hz[0]), np.full(n_modes, damping_range[0]),
                         np.full(n_modes, -np.inf)])
    hi = np.concatenate([np.full(n_modes, band_hz[1] * 1.2), np.full(n_modes, damping_range[1]),
                         np.full(n_modes, np.inf)])
    v0 = np.clip(np.concatenate([f0, z0, np.log(a0)]), lo + 1e-9, hi - 1e-9)
    sol = scipy.optimize.least_squares(resid, v0, bounds=(lo, hi), x_scale="jac", max_nfev=4000)
    fk, zk, ak = sol.x[:n_modes], sol.x[n_modes:2 * n_modes], np.exp(sol.x[2 * n_modes:])
    order = np.argsort(fk)
    rms_db = float(np.sqrt(np.mean(sol.fun**2)) * 10 / math.log(10))
    return {"freq_hz": [float(v) for v in fk[order]], "damping": [float(v) for v in zk[order]],
            "amplitude": [float(v) for v in ak[order]], "fit_rms_db": rms_db}


# ------------------------------------------------------------------------------------------
# Levels
# ------------------------------------------------------------------------------------------
def line_levels(x: np.ndarray, period_samples: float, orders: Sequence[float]) -> np.ndarray:
    """RMS of the lines at shaft ``orders`` (cycles per ``period_samples``) in each channel of
    ``x [C, N]``, by a joint least-squares fit of their sines and cosines (no leakage between
    them) -> ``[len(orders), C]``."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    t = np.arange(x.shape[-1]) / period_samples
    basis = np.concatenate([np.stack([np.cos(2 * np.pi * o * t), np.sin(2 * np.pi * o * t)], 1)
                            for o in orders], axis=1)
    coef = np.linalg.lstsq(basis, (x - x.mean(axis=-1, keepdims=True)).T, rcond=None)[0]
    return np.hypot(coef[0::2], coef[1::2]) / math.sqrt(2.0)


def solve_levels(total_power: float, line_power: float, share: float, sim_share: float,
                 bb_share: float) -> tuple[float, float, bool]:
    """Gear-signal power ``X`` and broadband power ``Y`` (the recording's units) such that
    ``X + Y + lines = total`` and ``sim_share X + bb_share Y = share total`` (the mesh-band power:
    the simulated gear signal has ``sim_share`` of its power there, the broadband ``bb_share``).
    Returns ``(X, Y, feasible)``; infeasible (the simulated gear signal less tonal than the
    recording): all the non-line power goes to the gear signal, ``Y = 0``."""
    rest = total_power - line_power
    if rest <= 0:
        raise ValueError("the shaft-order lines carry all of the recording's power")
    denom = sim_share - bb_share
    if denom <= 0:
        return rest, 0.0, False
    x = (share * total_power - bb_share * rest) / denom
    if not 0 < x <= rest:
        return (rest, 0.0, False) if x > rest else (1e-6 * rest, rest * (1 - 1e-6), False)
    return x, rest - x, True
