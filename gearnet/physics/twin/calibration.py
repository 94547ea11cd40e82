"""A gearbox's twin calibrated from its healthy recordings (``gearnet twin calibrate``).

From recordings of a healthy gearbox (the usual case in industry: no faulty data), the settings
of a simulated dataset of the same gearbox (docs/twin.md):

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
2. **Transfer-path envelope** (:func:`gearnet.physics.twin.envelope.fit_envelope`): per channel,
   ``n_modes`` housing modes whose summed power response fits the log of its Welch spectrum.
3. **Background spectrum and levels**: the RMS of the shaft-order lines of both shafts (orders
   up to ``z / 4`` of the monitored shaft, up to 3 of the mate's), the mesh-harmonic share and
   the kurtosis of each channel (:mod:`gearnet.physics.twin.healthy_stats`); the simulated gear
   signal's level and the broadband level then follow by :func:`solve_levels`.

:func:`calibrate` does it all and returns a ``data`` config that ``gearnet simulate --config``
takes (on top of ``data=spectraquest_twin``'s defaults).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.ndimage
import scipy.optimize

__all__ = ["MAX_RATE_HZ", "MESH_MISS_FACTOR", "MIN_RATE_HZ", "SpeedEstimate", "calibrate", "check_mesh_share",
           "estimate_speed", "line_levels", "mate_from_repeat", "measure_recording", "repeat_revolutions",
           "solve_levels"]

#: The sampling rates a calibration accepts [Hz]: an analyser's range (beyond, a wrong --shaft-hz).
MIN_RATE_HZ, MAX_RATE_HZ = 100.0, 2.0e6

LINE_DB = 6.0          # a harmonic counts as a line this far above its local median
N_HARMONICS = 100      # harmonics scored per candidate fundamental
MIN_MESH_ORDER = 8
MESH_HARMONICS = 4     # harmonics that define the mesh comb (all inside fs / 2.56)
TEETH_SHARE = 0.8      # z: the largest whose shaft lines reach this share of the best mean dB
WELCH_SAMPLES = 8192   # segment of the comb search
WELCH_FINE = 32768     # segment of the teeth search (at most a third of the record)
REPEAT_GAIN = 0.01     # a repeat over several revolutions must keep 1 % of what one leaves
#: a twin whose mesh share (mixture) differs from a channel's measured one by more than this factor
#: misses it: a warning naming the channel, an error when it misses on every channel
MESH_MISS_FACTOR = 2.0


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


def estimate_speed(x: np.ndarray, mesh_order: int | None = None, max_order: int = 400) -> SpeedEstimate:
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
    # on a finer spectrum (a wrong z puts its orders k z_true / z within a fraction of an order
    # of the true ones), lines within +-1 bin
    nfine = min(WELCH_FINE, 1 << int(math.floor(math.log2(max(x.shape[-1] // 3, 16)))))
    ff, pf = _welch_spectrum(x, nfine)
    dff = ff[1] - ff[0]
    tmax = np.clip(_tonality(pf, 81, peak_bins=1), 0.0, 40.0)
    base = float(np.median(tmax[(ff > 0) & (ff < top_f)]))  # what a bin without a line reads
    f_mesh = _peak_frequency(ff, pf, f_mesh, 2 * dff)[0]

    def mean_db(z):
        k = np.arange(1, z)  # the shaft orders below the mesh order
        return float(np.mean(tmax[np.round(f_mesh * k / z / dff).astype(int)])) - base

    if mesh_order is None:
        zs = np.arange(MIN_MESH_ORDER, max_order + 1)
        zs = zs[f_mesh / zs > 6 * dff]  # resolvable shaft lines
        md = np.array([mean_db(int(z)) for z in zs])
        z = int(zs[md >= TEETH_SHARE * md.max()].max())
    else:
        z = int(mesh_order)
    f0 = f_mesh / z
    sc = float(np.mean(ton[np.round(f0 * np.arange(1, min(N_HARMONICS, int(top_f / f0)) + 1)
                                    / df).astype(int)] > LINE_DB))
    if sc == 0.0:  # a lone tone (a pure sine): nothing says which shaft it belongs to
        raise ValueError(f"no shaft line beside the mesh line at {f_mesh:.4g} cycles/sample (a pure tone?): the shaft "
                         f"speed cannot be told (expected shaft orders or sidebands {LINE_DB:g} dB above the floor)")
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
    (``n / revolutions``), at least 0.8 of the largest gain over one revolution's average
    (gain: the share of what one revolution leaves that ``n`` revolutions keep); 1 when no gain
    reaches :data:`REPEAT_GAIN`.  Returns ``(n, kept [max_revs])``
    (the share for ``n = 1..max_revs``, channels pooled).  Two meshing gears of ``z1`` and ``z2``
    teeth repeat after ``z2 / gcd(z1, z2)`` revolutions of the first (the hunting period)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    x = x - x.mean(axis=-1, keepdims=True)
    revs = int(x.shape[-1] // period_samples) - 1
    max_revs = min(int(max_revs), revs // 2)  # at least two blocks per average
    if max_revs < 2:
        return 1, np.zeros(max(max_revs, 0))
    pos = np.arange(revs * samples_per_rev) * (period_samples / samples_per_rev)
    xa = np.stack([np.interp(pos, np.arange(x.shape[-1]), c) for c in x])
    total = float(np.sum(xa**2))
    kept = np.zeros(max_revs)
    for n in range(1, max_revs + 1):
        b = revs // n
        blocks = xa[:, : b * n * samples_per_rev].reshape(x.shape[0], b, n * samples_per_rev)
        share = float(np.sum(blocks.mean(axis=1) ** 2) * b) / total
        kept[n - 1] = (share - 1.0 / b) / (1.0 - 1.0 / b)
    gain = (kept - kept[0]) / max(1.0 - kept[0], 1e-12)  # of what one revolution leaves
    if gain.max() < REPEAT_GAIN:
        return 1, kept
    return int(np.flatnonzero(gain >= 0.8 * gain.max())[0]) + 1, kept


def mate_from_repeat(x: np.ndarray, period_samples: float, z: int, n_rep: int, max_ratio: int = 8) -> int | None:
    """Teeth of the mate: among ``z2`` in ``(z, max_ratio z]`` with ``z2 / gcd(z, z2) = n_rep``,
    the fewest whose shaft line (order ``z / z2``) stands within 3 dB of the highest above the
    spectrum's floor; None when the signal repeats every revolution (no hunting period seen)."""
    if n_rep <= 1:
        return None
    f, p = _power_spectrum(x)
    ton = _tonality(p, 41, peak_bins=4)
    df = f[1] - f[0]
    cands = [z2 for z2 in range(z + 1, max_ratio * z + 1) if z2 // math.gcd(z, z2) == n_rep]
    if not cands:
        return None
    f0 = 1.0 / period_samples
    level = {z2: float(ton[int(round(f0 * z / z2 / df))]) for z2 in cands}
    best = max(level.values())
    # a subharmonic mate (2 z2, 4 z2, ...) shows the same repeat: the fewest teeth whose line
    # stands within 3 dB of the best
    return min(z2 for z2, v in level.items() if v >= best - 3.0)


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


# ------------------------------------------------------------------------------------------
# The calibration
# ------------------------------------------------------------------------------------------
#: the calibration's own figures (the rig's windows, the envelope, the lines)
WINDOW = 2048
ENVELOPE_NPERSEG = 1024
SENSOR_RESONANCE = (25_000.0, 0.02)  # not seen below fs / 2.56: a stud-mounted IEPE's (assumed)


@dataclass
class RecordingStats:
    """What :func:`calibrate` measures on one healthy recording ``x [C, N]``."""

    name: str
    period_samples: float
    mesh_order: int
    mate_teeth: int | None
    power: np.ndarray       # [C] mean square (recording units^2)
    mesh_share: np.ndarray  # [C]
    kurtosis: np.ndarray    # [C] window means
    crest: np.ndarray       # [C]
    line_rms: np.ndarray    # [L, C]
    synchronous_share: np.ndarray | None = None  # [C] variance kept by the 1-revolution average
    residual_kurtosis: np.ndarray | None = None  # [C] window kurtosis of the signal less it


def _line_orders(z: int, z2: int) -> list[tuple[str, float, float]]:
    """(shaft, order on its shaft, order on the monitored shaft) of the lines the twin carries:
    orders 1..z/4 of the monitored shaft, 1..3 of the mate's (where not on the first's)."""
    out = [("pinion", float(k), float(k)) for k in range(1, max(2, z // 4) + 1)]
    for m in (1, 2, 3):
        o = m * z / z2
        if abs(o - round(o)) > 0.05:
            out.append(("gear", float(m), o))
    return out


def measure_recording(name: str, x: np.ndarray, teeth: int | None, z2: int | None = None) -> RecordingStats:
    """Speed, mesh order and the healthy statistics of one recording (rate in samples)."""
    from .healthy_stats import mesh_share, window_indicators

    x = np.atleast_2d(np.asarray(x, dtype=float))
    x = x - x.mean(axis=-1, keepdims=True)
    try:  # the estimate knows no file: name it
        est = estimate_speed(x, mesh_order=teeth)
    except ValueError as exc:
        raise ValueError(f"{name}: {exc}") from None
    z = est.mesh_order
    ind = window_indicators(x, WINDOW)
    share = mesh_share(x, 1.0, 1.0 / est.period_samples, z, WINDOW)
    lines = np.zeros((0, x.shape[0]))
    if z2 is not None:
        orders = [o for _, _, o in _line_orders(z, z2)]
        lines = line_levels(x, est.period_samples, orders)
    sync, resid = synchronous_residual(x, est.period_samples)
    return RecordingStats(name, est.period_samples, z, est.mate_teeth, np.mean(x**2, axis=-1),
                          share, ind["kurtosis"].mean(axis=-1), ind["crest"].mean(axis=-1), lines,
                          sync, window_indicators(resid, WINDOW)["kurtosis"].mean(axis=-1))


def synchronous_residual(x: np.ndarray, period_samples: float,
                         samples_per_rev: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """``(share [C], residual [C, M])``: the share of each channel's variance that its
    one-revolution synchronous average keeps, and the signal less that average, on the angle
    grid (``samples_per_rev`` per revolution; linear interpolation)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    x = x - x.mean(axis=-1, keepdims=True)
    revs = int(x.shape[-1] // period_samples) - 1
    pos = np.arange(revs * samples_per_rev) * (period_samples / samples_per_rev)
    xa = np.stack([np.interp(pos, np.arange(x.shape[-1]), c) for c in x])
    blocks = xa.reshape(x.shape[0], revs, samples_per_rev)
    avg = blocks.mean(axis=1, keepdims=True)
    resid = (blocks - avg).reshape(x.shape[0], -1)
    return 1.0 - resid.var(axis=-1) / xa.var(axis=-1), resid


def _impact_rate(path, fs_hz: float, gear: np.ndarray, bb_rms: float, target_kurtosis: float,
                 channel: int, seed: int) -> float | None:
    """Impacts per second at which the gear signal ``gear`` (the twin's, at sensor ``channel``,
    in the recording's units) plus the broadband of RMS ``bb_rms`` through ``path`` has the window
    kurtosis ``target_kurtosis`` (the recordings' mean): bisection on the rate, the mixture
    synthesised (window means of :data:`WINDOW` samples).  None (Gaussian) when even a Gaussian
    broadband gives at least the target."""
    from ..sensing.background import broadband
    from .healthy_stats import window_indicators

    n = gear.size
    rms = np.zeros(path.n_channels)
    rms[channel] = bb_rms

    def kurt(rate):
        b = broadband(path, fs_hz, n, rms, np.random.default_rng(seed), impact_rate_hz=rate)[channel]
        return float(np.mean(window_indicators(gear + b, WINDOW)["kurtosis"]))

    if kurt(None) >= target_kurtosis:
        return None
    lo, hi = math.log(1.0), math.log(fs_hz)
    if kurt(math.exp(lo)) < target_kurtosis:
        return math.exp(lo)
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        if kurt(math.exp(mid)) > target_kurtosis:
            lo = mid
        else:
            hi = mid
    return float(math.exp(0.5 * (lo + hi)))


def check_mesh_share(channels: Sequence[str], measured: Sequence[float], twin: Sequence[float], *, f_shaft: float,
                     teeth: int, mate_teeth: int, fs_hz: float) -> list[str]:
    """Compare the twin's mesh share (its gear signal and broadband mixed at the solved levels) with
    each channel's measured one; return a one-line warning per channel that misses it by more than
    :data:`MESH_MISS_FACTOR` (either way).  Raises ``ValueError`` naming the channels, the shaft
    speed, the teeth and the mesh frequency when every channel misses (no mesh tone matched: a
    wrong ``--shaft-hz`` puts the twin's mesh where its path carries nothing, a recording without
    a mesh tone has nothing to match).  (A mesh above the recorded band is refused before, by
    :meth:`gearnet.physics.dataset.settings.GeneratorConfig.check_physics`.)"""
    mesh_hz = teeth * f_shaft
    where = (f"shaft {f_shaft:.4g} Hz x {teeth} teeth = mesh {mesh_hz:.4g} Hz, mate {mate_teeth} teeth, "
             f"rate {fs_hz:.4g} Hz")

    def miss(m: float, t: float) -> bool:
        return not (t > 0 and m > 0 and 1 / MESH_MISS_FACTOR <= t / m <= MESH_MISS_FACTOR)

    missed = [i for i, (m, t) in enumerate(zip(measured, twin, strict=True)) if miss(m, t)]
    shares = ", ".join(f"{channels[i]} {100 * measured[i]:.3g} % vs {100 * twin[i]:.3g} %" for i in missed)
    if missed and len(missed) == len(channels):
        raise ValueError(f"twin calibrate: no mesh tone matched on any channel {list(channels)} ({where}): "
                         f"mesh share recorded vs twin {shares}, expected within a factor {MESH_MISS_FACTOR:g}; "
                         "check --shaft-hz (or --fs-hz), --teeth and --mate-teeth")
    return [f"twin calibrate: warning: channel {channels[i]!r}: the twin's mesh share {100 * twin[i]:.3g} % misses "
            f"the recorded {100 * measured[i]:.3g} % by more than a factor {MESH_MISS_FACTOR:g} ({where})"
            for i in missed]


def calibrate(recordings: Sequence[tuple[str, np.ndarray]], channel_names: Sequence[str], *,
              shaft_hz: float | None = None, fs_hz: float | None = None, teeth: int | None = None,
              mate_teeth: int | None = None, n_modes: int = 8, base_data: Mapping[str, Any],
              base_physics: Mapping[str, Any], base: Sequence[str] = ("data=spectraquest_twin",),
              seed: int = 0, reference_runs: int = 4) -> dict:
    """A twin's ``data`` and ``physics`` settings from healthy recordings ``[(name, x [C, N])]``.

    Exactly one of ``shaft_hz`` (e.g. from the file names: the rate follows from the shortest
    shaft period) and ``fs_hz`` (the speed follows) must be given.

    Parameters
    ----------
    recordings, channel_names : sequence
        Healthy recordings ``(name, x [C, N])`` in recording units; the ``C`` channel names.
    shaft_hz, fs_hz : float, optional
        The monitored shaft's speed at the lightest load [Hz]; the sampling rate [Hz].
    teeth, mate_teeth, n_modes : int, optional
        Teeth of the monitored gear and of its mate (default: estimated); modes per channel.
    base_data, base_physics : mapping
        The plain, resolved ``data`` and ``physics`` of the composition ``base`` the twin sits on
        (the caller composes it: :func:`gearnet.config.simulation_settings`).
    base : sequence of str
        That composition's group overrides, recorded in the result.
    seed, reference_runs : int
        Seed and number of the healthy reference runs that set the levels.

    Returns
    -------
    dict
        ``{"base", "data", "physics", "calibration"}`` (the estimates, the recordings' statistics).

    Raises
    ------
    ValueError
        Neither or both of ``shaft_hz`` and ``fs_hz``, no recording, or recordings that disagree.
    """
    import copy

    import scipy.signal

    from ..dataset.generator import GeneratorConfig, build_plan, simulate_runs
    from ..sensing.acquisition import StructuralPath
    from ..sensing.background import broadband
    from .envelope import fit_envelope
    from .healthy_stats import mesh_share, window_indicators

    if (shaft_hz is None) == (fs_hz is None):
        raise ValueError("twin calibrate: give exactly one of --shaft-hz (the rate follows from the "
                         "shaft period) and --fs-hz (the speed follows)")
    if not recordings:
        raise ValueError("twin calibrate: no healthy recording given")
    c = len(channel_names)
    first = [measure_recording(n, x, teeth) for n, x in recordings]
    orders = sorted({s.mesh_order for s in first})
    if len(orders) > 1:
        raise ValueError(f"twin calibrate: the recordings disagree on the mesh order ({orders}); "
                         f"give the monitored gear's teeth with --teeth")
    z = orders[0]
    mates = [s.mate_teeth for s in first if s.mate_teeth is not None]
    z2 = mate_teeth if mate_teeth is not None else (max(set(mates), key=mates.count) if mates else None)
    if z2 is None:
        raise ValueError("twin calibrate: no hunting period and mate line found in the recordings; "
                         "give the mate's teeth with --mate-teeth")
    stats = [measure_recording(n, x, z, z2) for n, x in recordings]
    periods = np.array([s.period_samples for s in stats])
    if fs_hz is None:
        fs_hz = float(shaft_hz * periods.min())  # the lightest-loaded (fastest) recording
    if not (math.isfinite(fs_hz) and MIN_RATE_HZ <= fs_hz <= MAX_RATE_HZ):
        how = ("given" if shaft_hz is None else
               f"--shaft-hz {shaft_hz:g} Hz x the shortest shaft period, {periods.min():.1f} samples")
        raise ValueError(f"twin calibrate: a sampling rate of {fs_hz:.4g} Hz ({how}): expected {MIN_RATE_HZ:g} to "
                         f"{MAX_RATE_HZ:g} Hz; check --shaft-hz (the monitored shaft's speed) or --fs-hz")
    speeds_hz = fs_hz / periods
    # the transfer-path envelope per channel: the mean Welch spectrum, mesh and shaft lines out
    f, psd = None, []
    for _, x in recordings:
        f, p = scipy.signal.welch(np.asarray(x, float) - np.mean(x, axis=-1, keepdims=True), fs=fs_hz,
                                  nperseg=ENVELOPE_NPERSEG, axis=-1)
        psd.append(p)
    psd = np.mean(psd, axis=0)
    f_shaft = float(np.mean(speeds_hz))
    keep = f > 10 * f_shaft  # below: the shaft-order lines, a few % of the power
    for h in range(1, int(f[-1] / (z * f_shaft)) + 2):
        keep &= np.abs(f - h * z * f_shaft) > 2.5 * (f[1] - f[0])
    band = (10 * f_shaft, fs_hz / 2.56)
    fits = [fit_envelope(f[keep], psd[ch][keep], n_modes, band, damping_range=(0.01, 0.3))
            for ch in range(c)]
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x7417]))
    freq, damp, part, shapes = [], [], [], np.zeros((c, c * n_modes))
    for ch, fit in enumerate(fits):
        a = np.asarray(fit["amplitude"])
        a = a / a.sum()  # the level is the gain's: participations of a 1 kg effective mass line
        for k in range(n_modes):
            sign = 1.0 if rng.random() < 0.5 else -1.0
            freq.append(fit["freq_hz"][k])
            damp.append(fit["damping"][k])
            part.append([math.sqrt(a[k] / 2.0), sign * math.sqrt(a[k] / 2.0)])
            shapes[ch, ch * n_modes + k] = 1.0
    path = StructuralPath(freq, damp, part, shapes, [SENSOR_RESONANCE[0]] * c, [SENSOR_RESONANCE[1]] * c)
    # the twin without background: its gear signal at each sensor, in m/s^2
    seg_s = WINDOW / fs_hz
    data_over = {"fs_hz": fs_hz, "speed_rpm": 60.0 * float(speeds_hz.max()), "segment_s": seg_s, "run_s": 8 * seg_s,
                 "speed_jitter": float((speeds_hz.max() - speeds_hz.min()) / (speeds_hz.max() + speeds_hz.min()))}
    physics_over = {"gear": {"teeth_pinion": int(z), "teeth_gear": int(z2)}}
    data = copy.deepcopy(dict(base_data))
    physics = copy.deepcopy(dict(base_physics))
    data.update(data_over)
    physics["gear"] = {**(physics.get("gear") or {}), **physics_over["gear"]}
    sensors = dict(data.get("sensors") or {})
    sensors.update({"names": list(channel_names), "path": path.to_dict(), "gain": None,
                    "background": {"relative": True, "broadband_rms": [0.0] * c, "lines": []}})
    data["sensors"] = sensors
    data["classes"] = {"healthy": {}}
    data["noise_snr_db"] = None
    data["segments_per_class"] = 8 * reference_runs
    data["units_per_class"] = min(int(data.get("units_per_class") or 1), reference_runs)
    data["protocol"] = "run"  # the reference runs are never split
    gen = GeneratorConfig.from_config(data, physics, seed)
    plan = build_plan(gen)[:reference_runs]
    sigs = simulate_runs(gen, plan, None)
    first_h = 1 if gen.sensors.keep_pinion else 0
    xs = np.concatenate([s.transpose(1, 0, 2).reshape(s.shape[1], -1) for s in sigs], axis=1)[first_h:]
    ref = np.sqrt(np.mean(xs**2, axis=1))
    sim_share = np.array([np.mean([mesh_share(s[:, first_h + ch].reshape(-1), fs_hz, r.speed_rpm / 60.0, z,
                                              WINDOW) for s, r in zip(sigs, plan, strict=True)])
                          for ch in range(c)])
    sim_kurt = np.array([np.mean(window_indicators(xs[ch], WINDOW)["kurtosis"]) for ch in range(c)])
    # broadband's own share of the mesh bands (its spectrum is the path's)
    bb = broadband(path, fs_hz, 64 * WINDOW, np.ones(c), np.random.default_rng(seed))
    bb_share = mesh_share(bb, fs_hz, f_shaft, z, WINDOW)
    # levels per channel, from the recordings' means
    power = np.mean([s.power for s in stats], axis=0)
    share = np.mean([s.mesh_share for s in stats], axis=0)
    kurt = np.mean([s.kurtosis for s in stats], axis=0)
    line_ms = np.mean([s.line_rms**2 for s in stats], axis=0)  # [L, C]
    share_min = np.min([s.mesh_share for s in stats], axis=0)
    gain, bb_rel, line_rel, rates, feasible, levels = [], [], [], [], [], []
    for ch in range(c):
        args = (float(power[ch]), float(line_ms[:, ch].sum()))
        xg, yb, ok = solve_levels(*args, float(share[ch]), float(sim_share[ch]), float(bb_share[ch]))
        target = "mean"
        if not ok:  # the twin's gear signal alone is less tonal than the recordings on average:
            # as much broadband as keeps the share at the least tonal recording's
            xg, yb, ok = solve_levels(*args, float(share_min[ch]), float(sim_share[ch]), float(bb_share[ch]))
            target = "lowest" if ok else "none"
        feasible.append(target)
        levels.append((xg, yb))
    twin_share = [(sim_share[ch] * xg + bb_share[ch] * yb) / power[ch] for ch, (xg, yb) in enumerate(levels)]
    notes = check_mesh_share(channel_names, [float(v) for v in share], twin_share, f_shaft=f_shaft, teeth=z,
                             mate_teeth=z2, fs_hz=fs_hz)
    for ch, (xg, yb) in enumerate(levels):
        gain.append(math.sqrt(xg) / ref[ch])
        bb_rel.append(math.sqrt(yb / xg))
        line_rel.append(np.sqrt(line_ms[:, ch] / xg))
        # the impacts that give the mixture the recordings' mean kurtosis
        rates.append(_impact_rate(path, fs_hz, xs[ch] * gain[-1], math.sqrt(yb), float(kurt[ch]), ch,
                                  seed) if yb > 0 else None)
    lines = [{"shaft": shaft, "order": o, "rms": [float(line_rel[ch][i]) for ch in range(c)]}
             for i, (shaft, o, _) in enumerate(_line_orders(z, z2))]
    rates_hz = [r if r is not None else float(fs_hz) for r in rates]
    sensors.update({"gain": [float(g) for g in gain], "units": "recording units",
                    "background": {"relative": True, "broadband_rms": [float(v) for v in bb_rel],
                                   "impact_rate_hz": rates_hz,
                                   "jitter_db": float(sensors.get("background", {}).get("jitter_db", 2.0))
                                   if isinstance(sensors.get("background"), dict) else 2.0,
                                   "lines": lines}})
    out_data = {**data_over, "sensors": sensors}
    calib = {
        "recordings": [{"name": s.name, "period_samples": float(s.period_samples),
                        "shaft_hz": float(fs_hz / s.period_samples), "mesh_order": int(s.mesh_order),
                        "mate_teeth": s.mate_teeth,
                        "rms": [float(v) for v in np.sqrt(s.power)],
                        "mesh_share": [float(v) for v in s.mesh_share],
                        "kurtosis": [float(v) for v in s.kurtosis],
                        "residual_kurtosis": [float(v) for v in s.residual_kurtosis],
                        "synchronous_share": [float(v) for v in s.synchronous_share],
                        "crest": [float(v) for v in s.crest]} for s in stats],
        "fs_hz": float(fs_hz), "mesh_order": int(z), "mate_teeth": int(z2),
        "rate_from": "shaft_hz x shortest period" if shaft_hz is not None else "given",
        "envelope_fit_rms_db": [float(fit["fit_rms_db"]) for fit in fits],
        "twin_gear_signal": {"rms_m_per_s2": [float(v) for v in ref],
                             "mesh_share": [float(v) for v in sim_share],
                             "kurtosis": [float(v) for v in sim_kurt]},
        "broadband_mesh_share": [float(v) for v in bb_share],
        "mesh_share_target": feasible,  # mean: the recordings' mean share; lowest: their
        # lowest (the twin's gear signal is less tonal than their mean); none: no broadband
        "twin_mesh_share": [float(v) for v in twin_share],  # the twin's mixture (gear signal + broadband)
        "warnings": notes,
    }
    return {"base": list(base), "data": out_data, "physics": physics_over, "calibration": calib}
