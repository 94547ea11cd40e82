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

The transmission path from the gear body to a housing sensor (docs/twin.md, "The transmission
path"): :class:`StructuralPath` is a modal model of the housing; the forces the bearings put on
it excite its modes (modal frequency, damping, participation of each bearing), every sensor reads
the modes through its own mode shape and its own mounted resonance:

4. :func:`path_response` - bearing forces at the internal rate -> housing acceleration at each
   sensor (one biquad per mode, :func:`mode_biquad`), then the sensor's resonance;
   :func:`path_accelerance` is the same path in closed form (the tests hold them to each other);
5. :func:`draw_path` - an installation drawn within documented ranges (:class:`PathRanges`);
6. :func:`internal_factor` - the whole decimation factor from the internal rate that the
   dynamics need to any output rate (the anti-alias FIR of step 2 then keeps ``fs / 2.56``).

The solvers in :mod:`gearnet.physics.dynamics.model`, :mod:`gearnet.physics.dynamics.fast` and
:mod:`gearnet.physics.contact.fast` only produce motion.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

__all__ = ["ANALYSER_FACTOR", "triangle_average", "design_antialias_fir", "antialias_decimate",
           "record_acceleration", "add_measurement_noise", "tachometer_pulses",
           "StructuralPath", "PathRanges", "draw_path", "path_response", "path_accelerance",
           "mode_biquad", "internal_factor", "MIN_INTERNAL_RATE_HZ", "MAX_PATH_MODES"]

#: The most housing modes a drawn transmission path may have (a calibration fits 8 per channel).
MAX_PATH_MODES = 64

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


# ------------------------------------------------------------------------------------------
# Output rate: whole decimation from the internal rate
# ------------------------------------------------------------------------------------------
#: The contact dynamics are integrated at one Dormand-Prince step per internal sample; their
#: accuracy is measured at 102.4 kHz (docs/physics.md, "Fast path"), so no internal rate is lower.
MIN_INTERNAL_RATE_HZ = 102_400.0


def internal_factor(fs_hz: float, min_internal_hz: float = MIN_INTERNAL_RATE_HZ) -> int:
    """The smallest whole factor ``q`` with ``q * fs_hz >= min_internal_hz``: the dynamics run at
    ``q * fs_hz`` and the output is decimated by ``q`` (any ``fs_hz > 0``; 25.6 kHz -> 4,
    12.906 kHz -> 8)."""
    if not (isinstance(fs_hz, (int, float, np.integer, np.floating)) and math.isfinite(fs_hz)
            and fs_hz > 0):
        raise ValueError(f"data.fs_hz = {fs_hz!r}: expected a finite rate > 0 Hz")
    return max(1, int(math.ceil(min_internal_hz / float(fs_hz) - 1e-9)))


# ------------------------------------------------------------------------------------------
# The transmission path: a modal model of the housing, and the sensors' resonances
# ------------------------------------------------------------------------------------------
def _floats(name: str, value, shape: tuple[int, ...]) -> tuple:
    a = np.asarray(value, dtype=float)
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise ValueError(f"StructuralPath.{name}: expected finite values of shape {shape}, got "
                         f"{np.shape(value)}")
    return tuple(tuple(float(v) for v in row) for row in a) if a.ndim == 2 else tuple(float(v) for v in a)


@dataclass(frozen=True)
class StructuralPath:
    """A housing's modal model, from the forces the bearings put on it to its sensors (SI).

    ``freq_hz [K]``, ``damping [K]`` (fraction of critical, < 1): the housing modes.
    ``participation [K][I]`` (1/kg): the generalised force on mode k per newton of input i over
    the modal mass, so the inputs drive ``q_k'' + 2 z_k w_k q_k' + w_k^2 q_k = sum_i
    participation[k][i] F_i``.  ``shapes [C][K]``: mode k's shape at sensor c, whose housing
    acceleration is ``sum_k shapes[c][k] q_k''``.  ``sensor_freq_hz [C]``, ``sensor_damping [C]``:
    each accelerometer's mounted resonance, a seismic sensor ``w_s^2 / (s^2 + 2 z_s w_s s +
    w_s^2)`` of the housing acceleration (gain 1 at DC).  ``inputs``: the names of the I forces.
    """

    freq_hz: tuple
    damping: tuple
    participation: tuple
    shapes: tuple
    sensor_freq_hz: tuple
    sensor_damping: tuple
    inputs: tuple = ("pinion_bearing", "gear_bearing")

    def __post_init__(self) -> None:
        k = len(np.atleast_1d(self.freq_hz))
        c = len(np.atleast_1d(self.sensor_freq_hz))
        n_in = len(self.inputs)
        for name, shape in (("freq_hz", (k,)), ("damping", (k,)), ("participation", (k, n_in)),
                            ("shapes", (c, k)), ("sensor_freq_hz", (c,)), ("sensor_damping", (c,))):
            object.__setattr__(self, name, _floats(name, getattr(self, name), shape))
        object.__setattr__(self, "inputs", tuple(str(v) for v in self.inputs))
        if min(self.freq_hz + self.sensor_freq_hz, default=1.0) <= 0:
            raise ValueError("StructuralPath: modal and sensor frequencies must be > 0 Hz")
        if not all(0 < z < 1 for z in self.damping + self.sensor_damping):
            raise ValueError("StructuralPath: damping ratios must lie in (0, 1) (underdamped modes)")

    @property
    def n_channels(self) -> int:
        """The number of sensors ``C``."""
        return len(self.sensor_freq_hz)

    def arrays(self):
        """``(f [K], z [K], P [K, I], S [C, K], f_s [C], z_s [C])`` as numpy arrays."""
        return (np.asarray(self.freq_hz), np.asarray(self.damping),
                np.asarray(self.participation).reshape(len(self.freq_hz), len(self.inputs)),
                np.asarray(self.shapes).reshape(self.n_channels, len(self.freq_hz)),
                np.asarray(self.sensor_freq_hz), np.asarray(self.sensor_damping))

    def to_dict(self) -> dict:
        """The path as plain lists (YAML, the store's attributes); :meth:`from_mapping` reads it back."""
        return {k: [list(r) for r in v] if k in ("participation", "shapes") else list(v)
                for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_mapping(cls, m) -> StructuralPath:
        """The path of a mapping of its fields (``data.sensors.path``, or :meth:`to_dict`'s output).

        Raises
        ------
        ValueError
            An unknown key, arrays of inconsistent shapes, a frequency <= 0 Hz or a damping
            ratio outside (0, 1).

        Examples
        --------
        >>> p = StructuralPath.from_mapping({"freq_hz": [3000.0], "damping": [0.02], "participation": [[1.0, 0.5]],
        ...                                  "shapes": [[1.0]], "sensor_freq_hz": [25000.0], "sensor_damping": [0.05]})
        >>> p.n_channels, StructuralPath.from_mapping(p.to_dict()) == p
        (1, True)
        """
        keys = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(m) - keys)
        if unknown:
            raise ValueError(f"data.sensors.path: unknown key(s) {unknown}: expected {sorted(keys)}")
        return cls(**{k: m[k] for k in keys if k in m})

    def with_changes(self, freq_scale=None, damping_scale=None, gain=None) -> StructuralPath:
        """The same housing remounted: modal frequencies x ``freq_scale [K]``, damping x
        ``damping_scale [K]``, each sensor's reading x ``gain [C]``."""
        f, z, p, s, fs_, zs = self.arrays()
        if freq_scale is not None:
            f = f * np.asarray(freq_scale, dtype=float)
        if damping_scale is not None:
            z = np.clip(z * np.asarray(damping_scale, dtype=float), 1e-4, 0.99)
        if gain is not None:
            s = s * np.asarray(gain, dtype=float)[:, None]
        return StructuralPath(f, z, p, s, fs_, zs, self.inputs)


@dataclass(frozen=True)
class PathRanges:
    """Ranges an installation's path is drawn from (:func:`draw_path`; docs/twin.md gives
    the sources): ``n_modes`` housing modes, log-uniform in ``freq_hz``, damping uniform in
    ``damping``, modal mass log-uniform in ``modal_mass_kg`` (participation of each bearing =
    ``U(-1, 1)`` / modal mass), mode shapes ``U(-1, 1)`` at each sensor, mounted resonance
    uniform in ``sensor_freq_hz`` with damping in ``sensor_damping``."""

    n_modes: int = 8
    freq_hz: tuple = (500.0, 10_000.0)
    damping: tuple = (0.01, 0.05)
    modal_mass_kg: tuple = (1.0, 10.0)
    sensor_freq_hz: tuple = (20_000.0, 30_000.0)
    sensor_damping: tuple = (0.01, 0.03)

    def __post_init__(self) -> None:
        n = self.n_modes
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_PATH_MODES:
            raise ValueError(f"data.sensors.ranges.n_modes = {n!r}: expected an integer in 1..{MAX_PATH_MODES} "
                             "(housing modes of the transmission path)")
        for name in ("freq_hz", "damping", "modal_mass_kg", "sensor_freq_hz", "sensor_damping"):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != 2 or not (0 < v[0] <= v[1]) or not all(map(math.isfinite, v)):
                raise ValueError(f"data.sensors.ranges.{name} = {list(getattr(self, name))!r}: "
                                 f"expected [low, high] with 0 < low <= high")
            if name.endswith("damping") and v[1] >= 1:
                raise ValueError(f"data.sensors.ranges.{name} = {list(v)}: expected ratios < 1")
            object.__setattr__(self, name, v)


def draw_path(rng: np.random.Generator, ranges: PathRanges, n_channels: int,
              inputs: tuple = ("pinion_bearing", "gear_bearing")) -> StructuralPath:
    """One installation's :class:`StructuralPath`, drawn from ``ranges`` with ``rng``."""
    k, n_in = ranges.n_modes, len(inputs)
    lo, hi = np.log(ranges.freq_hz)
    f = np.sort(np.exp(rng.uniform(lo, hi, k)))
    z = rng.uniform(*ranges.damping, k)
    mlo, mhi = np.log(ranges.modal_mass_kg)
    mass = np.exp(rng.uniform(mlo, mhi, k))
    p = rng.uniform(-1.0, 1.0, (k, n_in)) / mass[:, None]
    s = rng.uniform(-1.0, 1.0, (n_channels, k))
    fs_ = rng.uniform(*ranges.sensor_freq_hz, n_channels)
    zs = rng.uniform(*ranges.sensor_damping, n_channels)
    return StructuralPath(f, z, p, s, fs_, zs, tuple(inputs))


def _second_order(f_hz, damping, s):
    w = 2.0 * np.pi * np.asarray(f_hz, dtype=float)[..., None]
    z = np.asarray(damping, dtype=float)[..., None]
    return w, z, s * s + 2.0 * z * w * s + w * w


def path_accelerance(path: StructuralPath, f_hz) -> np.ndarray:
    """Closed form of the path: sensor reading per newton of each input (m/s^2 / N) at
    frequencies ``f_hz [F]``, complex ``[C, I, F]``:
    ``H_ci = S_c(s) sum_k shapes[c][k] participation[k][i] s^2 / (s^2 + 2 z_k w_k s + w_k^2)``,
    ``S_c = w_s^2 / (s^2 + 2 z_s w_s s + w_s^2)``, ``s = 2 pi j f``."""
    f, z, p, sh, fs_, zs = path.arrays()
    s = 2j * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float))
    _, _, den = _second_order(f, z, s)
    modal = s * s / den  # [K, F]
    ws, _, den_s = _second_order(fs_, zs, s)
    sensor = ws * ws / den_s  # [C, F]
    return sensor[:, None, :] * np.einsum("ck,ki,kf->cif", sh, p, modal)


#: The biquads are exact at this fraction of the internal rate when the mode lies above it: the
#: top of the usable band of any output rate (fs / 2.56 <= fs_int / 10.24 with q >= 4).
MATCH_FRACTION = 0.1


def mode_biquad(kind: str, freq_hz: float, damping: float, fs_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Digital filter ``(b, a)`` at ``fs_hz`` of one second-order section, ``w = 2 pi freq_hz``:

    * ``kind="mode"``: a housing mode's acceleration per unit modal force,
      ``H(s) = s^2 / (s^2 + 2 z w s + w^2)``;
    * ``kind="sensor"``: a seismic accelerometer's reading per unit housing acceleration,
      ``H(s) = w^2 / (s^2 + 2 z w s + w^2)``.

    The poles are those of the continuous section (``exp(p / fs_hz)``, as impulse invariance);
    the numerator is chosen so that the response is exact at DC and at
    ``f_m = min(freq_hz, 0.1 fs_hz)`` (complex, i.e. magnitude and phase), and for ``"mode"``
    keeps the double zero at DC (``b = (1 - z^-1)^2 (g0 + g1 z^-1)``: acceleration ~ w^2 far
    below the mode).  In the band up to ``0.1 fs_hz`` the relative error to ``H(j w)`` is below
    1e-4 for modes up to 0.035 ``fs_hz`` and below 1e-3 up to 0.08 ``fs_hz``; a sensor resonance
    anywhere below Nyquist stays within 1e-3 up to 0.1 ``fs_hz`` (tests/test_transfer_path.py).
    """
    if kind not in ("mode", "sensor"):
        raise ValueError(f"mode_biquad kind = {kind!r}: expected 'mode' or 'sensor'")
    if not (0 < damping < 1) or not (0 < freq_hz < 0.5 * fs_hz):
        raise ValueError(f"{kind} at {freq_hz:g} Hz (damping {damping:g}): expected 0 < damping < 1 "
                         f"and a frequency between 0 and the Nyquist frequency {0.5 * fs_hz:g} Hz")
    h = 1.0 / fs_hz
    w = 2.0 * math.pi * freq_hz
    p = complex(-damping * w, w * math.sqrt(1.0 - damping * damping))
    e = np.exp(p * h)
    a = np.array([1.0, -2.0 * e.real, abs(e) ** 2])
    f_m = min(freq_hz, MATCH_FRACTION * fs_hz)
    s = 2j * math.pi * f_m
    zi = np.exp(-2j * math.pi * f_m * h)  # z^-1 at f_m
    h_m = (s * s if kind == "mode" else w * w) / (s * s + 2.0 * damping * w * s + w * w)
    target = h_m * (a[0] + a[1] * zi + a[2] * zi * zi)  # B(z) at f_m
    if kind == "mode":  # B = (1 - z^-1)^2 (g0 + g1 z^-1): g0 + g1 zi = target / (1 - zi)^2
        t = target / (1.0 - zi) ** 2
        g1 = t.imag / zi.imag
        g0 = t.real - g1 * zi.real
        b = np.convolve([1.0, -2.0, 1.0], [g0, g1])
    else:  # B(1) = A(1) (unit DC gain) and B(zi) = target
        rows = np.array([[1.0, 1.0, 1.0], [1.0, zi.real, (zi * zi).real], [0.0, zi.imag, (zi * zi).imag]])
        b = np.linalg.solve(rows, np.array([a.sum(), target.real, target.imag]))
    return b, a


def _filter_from_rest(b, a, x):
    """``lfilter`` along the last axis from the steady state of a constant input ``x[..., 0]``."""
    zi = scipy.signal.lfilter_zi(b, a)
    return scipy.signal.lfilter(b, a, x, axis=-1, zi=zi * x[..., :1])[0]


def path_response(forces: np.ndarray, path: StructuralPath, fs_hz: float) -> np.ndarray:
    """Sensor readings (m/s^2) ``[..., C, N]`` from the path's input forces (N) ``[..., I, N]``
    sampled at ``fs_hz`` (the internal rate): each mode's acceleration is a :func:`mode_biquad`
    of its modal force, the housing acceleration at a sensor their sum by the mode shapes, read
    through the sensor's resonance.  Filters start in the steady state of the first sample (a
    static bearing load gives no acceleration); one row of the leading axes at a time."""
    forces = np.asarray(forces, dtype=float)
    f, z, p, sh, fs_, zs = path.arrays()
    if forces.shape[-2] != p.shape[1]:
        raise ValueError(f"path_response: {forces.shape[-2]} input forces, the path has "
                         f"{p.shape[1]} ({', '.join(path.inputs)})")
    lead = forces.shape[:-2]
    flat = forces.reshape((-1,) + forces.shape[-2:])
    modes = [mode_biquad("mode", fk, zk, fs_hz) for fk, zk in zip(f, z, strict=True)]
    sensors = [mode_biquad("sensor", fc, zc, fs_hz) for fc, zc in zip(fs_, zs, strict=True)]
    out = np.empty((flat.shape[0], sh.shape[0], flat.shape[-1]))
    for r in range(flat.shape[0]):
        acc = np.zeros((sh.shape[0], flat.shape[-1]))
        modal_force = p @ flat[r]  # [K, N]
        for k, (b, a) in enumerate(modes):
            acc += np.outer(sh[:, k], _filter_from_rest(b, a, modal_force[k]))
        for c, (b, a) in enumerate(sensors):
            out[r, c] = _filter_from_rest(b, a, acc[c])
    return out.reshape(lead + out.shape[1:])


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
