"""From simulated motion to a recorded signal: the acquisition chain.

A real analyser low-passes the transducer signal and samples it; gearnet does the same to the
simulated motion.  The displacement ``y`` is integrated at an internal rate a whole multiple
``q`` of the output rate; :func:`record_acceleration` turns it into the acceleration an
analyser would record:

1. :func:`triangle_average` - the triangle-weighted mean of ``y''`` around each internal sample
   (exact from samples of ``y``; a pre-filter with double zeros at every multiple of the internal
   rate);
2. :func:`antialias_decimate` - a Kaiser FIR low-pass (:func:`design_antialias_fir`, pass band
   ``fs / 2.56``, the analyser convention :data:`ANALYSER_FACTOR`) and every ``q``-th sample;
3. :func:`add_measurement_noise` - white measurement noise of a given RMS, from a seeded
   generator.

The tachometer (a once-per-revolution mark on a shaft, as the rig's encoders give it):
:func:`tachometer_pulses` turns a sampled shaft angle into pulse times
(:func:`gearnet.utils.pulses.window_pulses` then keeps, for each recorded segment, its pulses and
the nearest one on either side, so the shaft angle is known at every sample of the segment).

The transmission path from the gear body to a housing sensor belongs here too (see
``docs/architecture.md``); the solvers in :mod:`gearnet.physics.dynamics`,
:mod:`gearnet.physics.dynamics_fast` and :mod:`gearnet.physics.contact_fast` only produce motion.
"""

from __future__ import annotations

import numpy as np
import scipy.signal

__all__ = ["ANALYSER_FACTOR", "triangle_average", "design_antialias_fir", "antialias_decimate",
           "record_acceleration", "add_measurement_noise", "tachometer_pulses"]

# Analyser convention: usable band = fs / 2.56 (PHYSICS_FACTS §5).
ANALYSER_FACTOR = 2.56


def triangle_average(y: np.ndarray, h_s: float) -> np.ndarray:
    """Triangle-weighted mean of ``y''`` around each inner sample, from samples of ``y``.

    ``(y[n+1] - 2 y[n] + y[n-1]) / h^2 = int tri(t - t_n) y''(t) dt`` exactly, with the triangle
    ``tri(s) = (h - |s|) / h^2`` of width ``2 h`` (a second-order B-spline).  As a pre-filter
    before sampling ``y''`` it has double zeros at every multiple of ``1 / h``, which is where
    the components that fold onto low frequencies sit; its pass-band droop ``sinc^2(f h)`` is
    undone by :func:`design_antialias_fir` with ``triangle=True``.  Returns the ``n - 2`` inner
    samples (last axis).
    """
    y = np.asarray(y, dtype=float)
    return (y[..., 2:] - 2.0 * y[..., 1:-1] + y[..., :-2]) / (h_s * h_s)


def design_antialias_fir(factor: int, pass_frac: float = 1.0 / ANALYSER_FACTOR * 2,
                         atten_db: float = 90.0, triangle: bool = False) -> np.ndarray:
    """Kaiser-window low-pass FIR for decimating by ``factor`` (normalised to the input rate).

    Pass band up to ``pass_frac`` x the output Nyquist frequency (default 2/2.56 = 0.78125: the
    analyser's usable band fs/2.56); stop band from ``fs_out - f_pass``, so nothing that folds
    into the pass band survives with more than ``-atten_db``.  Odd length (linear phase).

    ``triangle=True``: the input is a :func:`triangle_average` (response ``sinc^2(f/fs_in)``);
    the taps are then convolved with the 3-tap symmetric FIR that best undoes ``sinc^2`` over the
    pass band (least squares; residual < 4e-4 at factor 4), so pre-filter x FIR is flat.
    """
    if factor < 1 or int(factor) != factor:
        raise ValueError(f"decimation factor = {factor!r}: expected an integer >= 1")
    factor = int(factor)
    f_pass = pass_frac * 0.5 / factor  # in units of the input rate
    if factor == 1:
        taps = np.array([1.0])
    else:
        f_stop = 1.0 / factor - f_pass
        numtaps, beta = scipy.signal.kaiserord(atten_db, (f_stop - f_pass) * 2.0)
        numtaps |= 1
        taps = scipy.signal.firwin(numtaps, 0.5 * (f_pass + f_stop), window=("kaiser", beta), fs=1.0)
    if triangle:
        f = np.linspace(0.0, f_pass, 512)
        s2 = np.sinc(f) ** 2
        basis = np.stack([np.ones_like(f), 2 * np.cos(2 * np.pi * f)], axis=1) * s2[:, None]
        c0, c1 = np.linalg.lstsq(basis, np.ones_like(f), rcond=None)[0]
        taps = np.convolve(taps, [c1, c0, c1])
    return taps


def antialias_decimate(x: np.ndarray, factor: int, taps: np.ndarray | None = None) -> np.ndarray:
    """Low-pass with :func:`design_antialias_fir` and keep every ``factor``-th sample (zero phase,
    ``scipy.signal.resample_poly``); output sample m is input sample ``factor * m``."""
    taps = design_antialias_fir(factor) if taps is None else taps
    if factor == 1 and taps.size == 1:
        return np.asarray(x) * taps[0]
    return scipy.signal.resample_poly(x, 1, factor, axis=-1, window=taps)


def record_acceleration(y_m: np.ndarray, fs_internal_hz: float, factor: int, taps: np.ndarray,
                        start: int, n_samples: int) -> np.ndarray:
    """The recorded acceleration (m/s^2) at ``fs_internal_hz / factor`` from displacements
    ``y_m [..., n]`` (m) at the internal rate: :func:`triangle_average` then
    :func:`antialias_decimate` with ``taps`` (designed with ``triangle=True``); output samples
    ``start .. start + n_samples`` of the decimated signal."""
    accel = triangle_average(y_m, 1.0 / fs_internal_hz)
    return antialias_decimate(accel, factor, taps)[..., start:start + n_samples]


def add_measurement_noise(signal: np.ndarray, rms: float | None, seed: int) -> np.ndarray:
    """``signal`` plus white Gaussian noise of standard deviation ``rms`` (the signal's units),
    drawn from ``numpy.random.default_rng(seed)``; the signal itself where ``rms`` is 0 or None."""
    if not rms:
        return signal
    rng = np.random.default_rng(seed)
    return signal + rng.normal(0.0, rms, signal.shape)


def tachometer_pulses(angle_rad: np.ndarray, t0_s: float, dt_s: float,
                      pulses_per_rev: int = 1) -> np.ndarray:
    """Times (s) at which a shaft passes its ``pulses_per_rev`` evenly spaced marks (one at angle
    0), from its angle ``angle_rad [n]`` (rad, increasing) sampled at ``t0_s + i dt_s``.

    Each crossing of ``2 pi m / pulses_per_rev`` is located by linear interpolation of the angle
    between the two samples around it (the angle is smooth: at 25.6 kHz and 1200 rpm the error
    is below 1e-11 s).  The samples must be dense enough that the shaft passes at most one mark
    between two of them."""
    a = np.asarray(angle_rad, dtype=float)
    if a.ndim != 1 or a.size < 2:
        raise ValueError(f"angle_rad must be 1-D with >= 2 samples, got shape {a.shape}")
    per = 2.0 * np.pi / int(pulses_per_rev)
    mark = np.floor(a / per)
    step = np.diff(mark)
    if step.min() < 0 or step.max() > 1:
        raise ValueError("tachometer_pulses: the angle must increase by less than one mark spacing "
                         "per sample")
    i = np.flatnonzero(step > 0)
    frac = ((mark[i] + 1.0) * per - a[i]) / (a[i + 1] - a[i])
    return t0_s + (i + frac) * dt_s
