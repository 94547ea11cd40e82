"""Background vibration that every real gearbox has, as its sensors read it.

A housing accelerometer on a healthy gearbox reads far more than the gear mesh: the rig in
``../shared/data`` carries only 8-19 % of its healthy power on the mesh harmonics.  The rest is
background, of two kinds (docs/twin.md, "Background"):

* **shaft-order lines** (:class:`ShaftLine`, :func:`shaft_lines`): sinusoids locked to a shaft's
  angle, at its order ``n`` (unbalance 1x, misalignment 2x, of the pinion and of the gear shaft,
  and whatever other orders a calibration finds), ``sqrt(2) A cos(n theta(t) + phi)`` with ``A``
  the line's RMS at the sensor and ``phi`` drawn per run;
* **broadband structure-borne vibration** (:func:`broadband`): forces of no fixed period
  (rolling bearings, friction, rattle, the motor, the brake) put on the housing at its
  bearings, white and independent at each input, so that each sensor reads them through its own
  path: power spectral density ``G(f) = sum_i |H_ci(f)|^2`` (the path's accelerance,
  :func:`~gearnet.physics.sensing.acquisition.path_accelerance`), scaled to a given RMS.  The forces
  are Gaussian, or (``impact_rate_hz``) random impacts: a Poisson train of Gaussian-amplitude
  impulses at that rate per input, whose response is a shot noise of kurtosis
  ``3 + 3 sum_i int h_ci^4 / (lambda (sum_i int h_ci^2)^2)`` - the rig's healthy residual
  (its signal less the synchronous average) has kurtosis 3.6-7.1, not 3.  Realised at the
  output rate in the frequency domain (the exact complex path, one FFT per input and sensor).

The white measurement noise of the sensor and the analyser stays in
:func:`~gearnet.physics.sensing.acquisition.add_measurement_noise`.  Levels are per installation
(``data.sensors.background``, :class:`BackgroundSettings`); :func:`spectral_power` measures a
signal's power in frequency bands the same way the calibration and the tests do.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..checks import check_number
from .acquisition import StructuralPath, path_accelerance

__all__ = ["ShaftLine", "BackgroundSettings", "shaft_lines", "broadband", "broadband_shape",
           "spectral_power", "shot_noise_kurtosis", "SHAFTS"]

SHAFTS = ("pinion", "gear")


@dataclass(frozen=True)
class ShaftLine:
    """One shaft-order line: ``order`` (cycles per revolution of ``shaft``) and its RMS at each
    sensor, ``rms [C]`` in the signal's units (m/s^2 unless the sensors have a gain)."""

    shaft: str
    order: float
    rms: tuple

    def __post_init__(self) -> None:
        if self.shaft not in SHAFTS:
            raise ValueError(f"data.sensors.background.lines: shaft = {self.shaft!r}: expected one of "
                             f"{', '.join(SHAFTS)}")
        check_number("data.sensors.background.lines", "order", self.order, lo=0, lo_open=True)
        rms = tuple(float(check_number("data.sensors.background.lines", "rms", v, lo=0))
                    for v in np.atleast_1d(self.rms))
        object.__setattr__(self, "rms", rms)
        object.__setattr__(self, "order", float(self.order))

    @classmethod
    def from_mapping(cls, m: Mapping) -> ShaftLine:
        """The line of a ``data.sensors.background.lines`` entry (``shaft``, ``order``, ``rms``).

        Raises
        ------
        ValueError
            An unknown key or shaft, an order <= 0 or a negative RMS.

        Examples
        --------
        >>> ShaftLine.from_mapping({"shaft": "pinion", "order": 1, "rms": [0.1, 0.2]})
        ShaftLine(shaft='pinion', order=1.0, rms=(0.1, 0.2))
        """
        unknown = sorted(set(m) - {"shaft", "order", "rms"})
        if unknown:
            raise ValueError(f"data.sensors.background.lines: unknown key(s) {unknown}: expected "
                             f"shaft, order, rms")
        return cls(str(m.get("shaft")), m.get("order"), m.get("rms"))


@dataclass(frozen=True)
class BackgroundSettings:
    """Background levels of an installation, per sensor ``c`` (``C`` sensors).

    ``lines``: the shaft-order lines.  ``broadband_rms [C]``: RMS of the broadband
    structure-borne vibration at each sensor (signal units).  ``jitter_db``: per run, every
    level is multiplied by ``10^(U(-j, j) / 20)`` (a remounted sensor, another session: the rig's
    healthy a1 carries 2-2.4x the power of its broken-gear session at every load).
    ``impact_rate_hz``: the broadband forces are impacts at this mean rate per input (None:
    Gaussian); one value, or one per sensor (each sensor then reads its own train).
    """

    lines: tuple = ()
    broadband_rms: tuple = ()
    jitter_db: float = 0.0
    impact_rate_hz: float | None = None

    def __post_init__(self) -> None:
        lines = tuple(v if isinstance(v, ShaftLine) else ShaftLine.from_mapping(v) for v in self.lines)
        object.__setattr__(self, "lines", lines)
        bb = tuple(float(check_number("data.sensors.background", "broadband_rms", v, lo=0))
                   for v in np.atleast_1d(self.broadband_rms))
        object.__setattr__(self, "broadband_rms", bb)
        object.__setattr__(self, "jitter_db", check_number("data.sensors.background", "jitter_db",
                                                           self.jitter_db, lo=0, hi=40))
        if self.impact_rate_hz is not None:
            rates = tuple(check_number(
                "data.sensors.background", "impact_rate_hz", v, lo=0, lo_open=True,
                what=" (impacts per second at each bearing; null: Gaussian broadband)")
                for v in np.atleast_1d(self.impact_rate_hz))
            object.__setattr__(self, "impact_rate_hz", rates[0] if len(rates) == 1 else rates)

    def check_channels(self, n_channels: int) -> None:
        """Refuse (``ValueError``) per-sensor levels or impact rates whose count is not ``n_channels``
        (one impact rate for all sensors is allowed)."""
        rates = () if self.impact_rate_hz is None else np.atleast_1d(self.impact_rate_hz)
        if len(rates) > 1 and len(rates) != n_channels:
            raise ValueError(f"data.sensors.background.impact_rate_hz: {len(rates)} values for "
                             f"{n_channels} sensor(s): expected one, or one per sensor")
        for what, values in [("broadband_rms", self.broadband_rms)] + [
                (f"lines[{i}].rms", ln.rms) for i, ln in enumerate(self.lines)]:
            if values and len(values) != n_channels:
                raise ValueError(f"data.sensors.background.{what}: {len(values)} value(s) for "
                                 f"{n_channels} sensor(s): expected one per sensor")


def shaft_lines(lines: Sequence[ShaftLine], theta_rad: Mapping[str, np.ndarray], n_channels: int,
                rng: np.random.Generator, gain: np.ndarray | None = None) -> np.ndarray:
    """The lines' sum ``[C, N]`` over the shaft angles ``theta_rad[shaft] [N]`` (rad, at the
    output samples): line l at sensor c is ``sqrt(2) A_lc g_lc cos(n_l theta + phi_lc)``, phases
    ``phi`` uniform from ``rng``, ``g [L, C]`` an optional per-run gain."""
    n = len(next(iter(theta_rad.values()))) if theta_rad else 0
    out = np.zeros((n_channels, n))
    for i, line in enumerate(lines):
        phi = rng.uniform(0.0, 2.0 * np.pi, n_channels)
        amp = math.sqrt(2.0) * np.asarray(line.rms, dtype=float)
        if gain is not None:
            amp = amp * gain[i]
        out += amp[:, None] * np.cos(line.order * np.asarray(theta_rad[line.shaft])[None, :]
                                     + phi[:, None])
    return out


def broadband_shape(path: StructuralPath, fs_hz: float, n: int) -> np.ndarray:
    """``sqrt(G(f))`` on the ``rfft`` grid of ``n`` samples at ``fs_hz``, ``[C, n // 2 + 1]``,
    normalised so that a unit-variance white input gives unit expected power: ``G(f) = sum_i
    |H_ci(f)|^2`` of the path (white, independent forces at its inputs)."""
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    g = np.sum(np.abs(path_accelerance(path, f)) ** 2, axis=1)  # [C, F]
    g[:, 0] = 0.0  # no DC
    w = np.full(f.size, 2.0)  # one-sided weights of the rfft bins
    w[0] = 1.0
    if n % 2 == 0:
        w[-1] = 1.0
    norm = np.sum(w * g, axis=1, keepdims=True) / n
    return np.sqrt(g / np.where(norm > 0, norm, 1.0))


def broadband(path: StructuralPath, fs_hz: float, n: int, rms: Sequence[float],
              rng: np.random.Generator, impact_rate_hz=None,
              response: np.ndarray | None = None) -> np.ndarray:
    """Broadband structure-borne vibration ``[C, n]`` at ``fs_hz`` with expected RMS ``rms[c]``:
    unit-variance white forces at each of the path's inputs - Gaussian, or impacts (a sample is
    an impulse with probability ``impact_rate_hz / fs_hz``, Gaussian amplitude; one rate, or one
    per sensor, each then with its own inputs) - through the path's complex accelerance
    (circular convolution over the ``n`` samples) and, if given, an extra real
    ``response [n // 2 + 1]`` (the analyser's anti-alias filter)."""
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    h = path_accelerance(path, f)  # [C, I, F]
    h[:, :, 0] = 0.0
    if response is not None:
        h = h * np.asarray(response, dtype=float)[None, None, :]
    w = np.full(f.size, 2.0)
    w[0] = 1.0
    if n % 2 == 0:
        w[-1] = 1.0
    power = np.einsum("f,cif->c", w, np.abs(h) ** 2) / n  # expected power for unit white inputs
    n_in = h.shape[1]

    def inputs(rate):
        if rate is None:
            return rng.standard_normal((n_in, n))
        p_imp = min(1.0, float(rate) / fs_hz)
        return (rng.random((n_in, n)) < p_imp) * rng.standard_normal((n_in, n)) / math.sqrt(p_imp)

    rates = None if impact_rate_hz is None else np.atleast_1d(impact_rate_hz)
    if rates is None or rates.size == 1:
        u = np.fft.rfft(inputs(None if rates is None else rates[0]), axis=-1)
        x = np.fft.irfft(np.einsum("cif,if->cf", h, u), n=n, axis=-1)
    else:  # one train per sensor
        x = np.stack([np.fft.irfft(np.einsum("if,if->f", h[ch], np.fft.rfft(inputs(rates[ch]), axis=-1)),
                                   n=n) for ch in range(h.shape[0])])
    scale = np.asarray(rms, dtype=float) / np.sqrt(np.where(power > 0, power, 1.0))
    return x * scale[:, None]


def spectral_power(x: np.ndarray, fs_hz: float, bands_hz: Sequence[tuple[float, float]] | None = None,
                   nperseg: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """Power of ``x [..., N]`` (its mean square, mean removed) and, per band ``(lo, hi)`` Hz, the
    share of it there, from the Welch periodogram (Hann, ``nperseg`` samples, half overlap,
    ``scipy.signal.welch``): ``(power [...], shares [..., B])``."""
    import scipy.signal

    x = np.asarray(x, dtype=float)
    nper = min(int(nperseg), x.shape[-1])
    f, p = scipy.signal.welch(x - x.mean(axis=-1, keepdims=True), fs=fs_hz, nperseg=nper, axis=-1)
    total = p.sum(axis=-1)
    shares = []
    for lo, hi in bands_hz or ():
        m = (f >= lo) & (f <= hi)
        shares.append(p[..., m].sum(axis=-1) / np.where(total > 0, total, 1.0))
    power = np.mean((x - x.mean(axis=-1, keepdims=True)) ** 2, axis=-1)
    return power, (np.stack(shares, axis=-1) if shares else np.zeros(x.shape[:-1] + (0,)))


def shot_noise_kurtosis(path: StructuralPath, fs_hz: float, impact_rate_hz: float,
                        n: int = 1 << 15) -> np.ndarray:
    """Kurtosis of the impact broadband at each sensor, from its impulse responses ``h_ci``
    (inverse FFT of the accelerance): ``3 + 3 sum_i sum h_ci^4 / (p (sum_i sum h_ci^2)^2)`` with
    ``p = impact_rate_hz / fs_hz`` impulses per sample (the fourth cumulant of a Poisson train
    of Gaussian impulses over the square of its variance) -> ``[C]``."""
    f = np.fft.rfftfreq(n, 1.0 / fs_hz)
    h = path_accelerance(path, f)
    h[:, :, 0] = 0.0
    imp = np.fft.irfft(h, n=n, axis=-1)  # [C, I, n]
    p_imp = min(1.0, impact_rate_hz / fs_hz)
    s2 = np.sum(imp**2, axis=(1, 2))
    s4 = np.sum(imp**4, axis=(1, 2))
    return 3.0 + 3.0 * (1.0 - p_imp) * s4 / (p_imp * s2 * s2)
