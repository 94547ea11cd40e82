"""The sensors of a simulated installation: which channels a store holds and how each is read.

``data.sensors`` (``null``: the store holds the pinion's vertical acceleration alone, as before)
describes housing accelerometers, as a test rig has them (docs/twin.md, "The transmission path"):

* ``names``: the housing channels (e.g. ``[a1, a2, a3, a4]``); ``keep_pinion``: the pinion's
  acceleration stays channel 0 (``pinion_accel_y_m_per_s2``);
* the transmission path (:class:`~gearnet.physics.sensing.acquisition.StructuralPath`): ``path`` given
  (a calibration's), or drawn once per installation from ``ranges``
  (:class:`~gearnet.physics.sensing.acquisition.PathRanges`) with ``installation_seed`` (``null``: the
  dataset's seed); its inputs are the forces the two bearings put on the housing,
  ``k_r y + c_r y'`` of pinion and gear;
* ``remount``: per run, the same housing remounted and re-instrumented: modal frequencies x
  ``(1 + U(-freq, freq))``, damping x ``(1 + U(-damping, damping))``, each sensor's reading x
  ``10^(U(-gain_db, gain_db) / 20)``;
* ``background`` (:class:`~gearnet.physics.sensing.background.BackgroundSettings`): shaft-order lines and
  broadband structure-borne vibration, each level per sensor, absolute or (``relative: true``)
  a multiple of the healthy gear signal's RMS at that sensor (the dataset's reference runs);
* ``gain [C]``: the signal's units per m/s^2 at each sensor (a recording's units, from a
  calibration; default 1: m/s^2) and ``units``, their name.

:func:`sensor_signals` turns one run's bearing forces and shaft angles into its housing channels:
path at the internal rate -> anti-alias FIR and decimation -> + lines + broadband -> x gain.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..checks import check_number
from .acquisition import (
    PathRanges,
    StructuralPath,
    antialias_decimate,
    draw_path,
    path_response,
)
from .background import BackgroundSettings, broadband, shaft_lines

__all__ = ["SensorSettings", "SensorLevels", "Remount", "PINION_CHANNEL", "BEARING_DOFS",
           "bearing_forces", "sensor_signals"]

PINION_CHANNEL = "pinion_accel_y_m_per_s2"
#: states y1, y2, y1', y2' of the 6-DOF model (the bearings' deflections and their rates)
BEARING_DOFS = (0, 1, 6, 7)
_KEYS = ("names", "keep_pinion", "path", "ranges", "installation_seed", "remount", "background",
         "gain", "units")


@dataclass(frozen=True)
class Remount:
    """Per-run changes of a remounted, re-instrumented installation (fractions, dB)."""

    freq: float = 0.0
    damping: float = 0.0
    gain_db: float = 0.0

    def __post_init__(self) -> None:
        check_number("data.sensors.remount", "freq", self.freq, lo=0, hi=0.5)
        check_number("data.sensors.remount", "damping", self.damping, lo=0, hi=0.9)
        check_number("data.sensors.remount", "gain_db", self.gain_db, lo=0, hi=40)


@dataclass(frozen=True)
class SensorSettings:
    """Validated ``data.sensors`` (module docstring).  Build with :meth:`from_mapping`."""

    names: tuple
    keep_pinion: bool = True
    path: StructuralPath | None = None
    ranges: PathRanges = PathRanges()
    installation_seed: int | None = None
    remount: Remount = Remount()
    background: BackgroundSettings = BackgroundSettings()
    relative: bool = True
    gain: tuple = ()
    units: str = "m/s^2"

    @classmethod
    def from_mapping(cls, m: Mapping | None) -> SensorSettings | None:
        """The validated ``data.sensors`` mapping; None for None (the pinion channel alone).

        Parameters
        ----------
        m : Mapping or None
            ``names`` (distinct housing channels) and optionally ``keep_pinion``, ``path``,
            ``ranges``, ``installation_seed``, ``remount``, ``background``, ``gain``, ``units``.

        Returns
        -------
        SensorSettings or None

        Raises
        ------
        ValueError
            Not a mapping, an unknown key, missing or repeated names, a path of another sensor
            count, or a value out of range (each naming its ``data.sensors`` key).
        """
        if m is None:
            return None
        if not isinstance(m, Mapping):
            raise ValueError(f"data.sensors = {m!r}: expected a mapping (names, path, ranges, ...) or null")
        unknown = sorted(set(m) - set(_KEYS))
        if unknown:
            raise ValueError(f"data.sensors: unknown key(s) {unknown}: expected {list(_KEYS)}")
        names = m.get("names")
        if isinstance(names, str) or not names or len(set(map(str, names))) != len(names):
            raise ValueError(f"data.sensors.names = {names!r}: expected a list of distinct channel names")
        names = tuple(str(n) for n in names)
        if PINION_CHANNEL in names:
            raise ValueError(f"data.sensors.names: {PINION_CHANNEL!r} is the pinion channel "
                             f"(data.sensors.keep_pinion), not a housing sensor")
        path = m.get("path")
        path = None if path is None else StructuralPath.from_mapping(dict(path))
        if path is not None and path.n_channels != len(names):
            raise ValueError(f"data.sensors.path has {path.n_channels} sensor(s), data.sensors.names "
                             f"{len(names)}: expected one path row per name")
        ranges = PathRanges(**_mapping("ranges", m.get("ranges"), PathRanges))
        seed = m.get("installation_seed")
        if seed is not None:
            seed = int(check_number("data.sensors", "installation_seed", seed, lo=0, integer=True))
        remount = Remount(**_mapping("remount", m.get("remount"), Remount))
        bg = dict(m.get("background") or {})
        relative = bg.pop("relative", True)
        if not isinstance(relative, bool):
            raise ValueError(f"data.sensors.background.relative = {relative!r}: expected true or false")
        unknown = sorted(set(bg) - {"lines", "broadband_rms", "jitter_db", "impact_rate_hz"})
        if unknown:
            raise ValueError(f"data.sensors.background: unknown key(s) {unknown}: expected relative, "
                             f"lines, broadband_rms, jitter_db, impact_rate_hz")
        background = BackgroundSettings(lines=tuple(bg.get("lines") or ()),
                                        broadband_rms=tuple(bg.get("broadband_rms") or ()),
                                        jitter_db=bg.get("jitter_db", 0.0),
                                        impact_rate_hz=bg.get("impact_rate_hz"))
        background.check_channels(len(names))
        gain = m.get("gain")
        gain = (1.0,) * len(names) if gain is None else tuple(
            check_number("data.sensors", "gain", g, lo=0, lo_open=True) for g in np.atleast_1d(gain))
        if len(gain) != len(names):
            raise ValueError(f"data.sensors.gain: {len(gain)} value(s) for {len(names)} sensor(s): "
                             f"expected one per sensor")
        keep = m.get("keep_pinion", True)
        if not isinstance(keep, bool):
            raise ValueError(f"data.sensors.keep_pinion = {keep!r}: expected true or false")
        return cls(names, keep, path, ranges, seed, remount, background, relative, gain,
                   str(m.get("units") or "m/s^2"))

    def to_dict(self, dataset_seed: int) -> dict:
        """Plain values (YAML), with the installation's path as drawn."""
        def plain(v):
            if isinstance(v, (tuple, list)):
                return [plain(x) for x in v]
            if isinstance(v, dict):
                return {k: plain(x) for k, x in v.items()}
            return v

        bg = self.background
        return {"names": list(self.names), "keep_pinion": self.keep_pinion,
                "path": self.installation(dataset_seed).to_dict(), "path_given": self.path is not None,
                "ranges": plain(dataclasses.asdict(self.ranges)),
                "installation_seed": self.installation_seed,
                "remount": dataclasses.asdict(self.remount),
                "background": {"relative": self.relative, "jitter_db": bg.jitter_db,
                               "impact_rate_hz": (list(bg.impact_rate_hz) if isinstance(bg.impact_rate_hz, tuple)
                                                  else bg.impact_rate_hz),
                               "broadband_rms": list(bg.broadband_rms),
                               "lines": [{"shaft": ln.shaft, "order": ln.order, "rms": list(ln.rms)}
                                         for ln in bg.lines]},
                "gain": list(self.gain), "units": self.units}

    @property
    def channel_names(self) -> tuple[str, ...]:
        """The store's channels: the pinion channel (with ``keep_pinion``), then the sensors."""
        return ((PINION_CHANNEL,) if self.keep_pinion else ()) + self.names

    def installation(self, dataset_seed: int) -> StructuralPath:
        """The installation's path: the given one, or drawn from ``ranges`` with
        ``installation_seed`` (default the dataset's seed, through its own ``SeedSequence``)."""
        if self.path is not None:
            return self.path
        seed = dataset_seed if self.installation_seed is None else self.installation_seed
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5E4502]))
        return draw_path(rng, self.ranges, len(self.names))

    def settle_s(self, dataset_seed: int, time_constants: float) -> float:
        """``time_constants`` x the slowest decay time ``1 / (z w)`` of the path's modes and
        sensors (damping and frequency at their lowest remounted values)."""
        f, z, _, _, fs_, zs = self.installation(dataset_seed).arrays()
        lo = (1.0 - self.remount.freq) * (1.0 - self.remount.damping)
        rate = min(np.min(z * 2 * np.pi * f), np.min(zs * 2 * np.pi * fs_)) * lo
        return float(time_constants / rate)


def _mapping(key: str, value, cls) -> dict:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"data.sensors.{key} = {value!r}: expected a mapping")
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(value) - known)
    if unknown:
        raise ValueError(f"data.sensors.{key}: unknown key(s) {unknown}: expected {sorted(known)}")
    return {k: (tuple(v) if isinstance(v, list) else v) for k, v in value.items()}


@dataclass(frozen=True)
class SensorLevels:
    """Absolute levels of a dataset (signal units before ``gain``, i.e. m/s^2): measurement
    noise per channel (all channels, pinion first), broadband RMS and line RMS per sensor."""

    noise_rms: tuple
    broadband_rms: tuple
    line_rms: tuple  # [L][C]

    def to_dict(self) -> dict:
        """The levels as plain lists (the store's attributes)."""
        return {"noise_rms": list(self.noise_rms), "broadband_rms": list(self.broadband_rms),
                "line_rms": [list(r) for r in self.line_rms]}


def bearing_forces(dofs: np.ndarray, stiffness_n_per_m: float, damping_n_s_per_m: float) -> np.ndarray:
    """Forces (N) the pinion and gear bearings put on the housing, ``[..., 2, N]``, from the
    states ``y1, y2, y1', y2'`` ``[..., N, 4]``: ``k_r y + c_r y'`` (the bearing is the only
    link between a gear body and the housing in the 6-DOF model)."""
    d = np.asarray(dofs, dtype=float)
    return np.stack([stiffness_n_per_m * d[..., 0] + damping_n_s_per_m * d[..., 2],
                     stiffness_n_per_m * d[..., 1] + damping_n_s_per_m * d[..., 3]], axis=-2)


def sensor_signals(st: SensorSettings, levels: SensorLevels | None, path: StructuralPath,
                   forces: np.ndarray, fs_internal_hz: float, factor: int, taps: np.ndarray,
                   first: int, n: int, theta: Mapping[str, np.ndarray], rng: np.random.Generator,
                   background: bool = True) -> np.ndarray:
    """One run's housing channels ``[C, n]`` (signal units).

    ``forces [2, N]`` (N) at the internal rate from step 0 (the run's static start);
    ``taps``: the plain anti-alias FIR for ``factor`` (:func:`design_antialias_fir`); output
    sample ``j`` is internal step ``first + factor j`` (``first`` a multiple of ``factor``);
    ``theta[shaft] [n]``: shaft angles (rad) at the output samples.  ``rng`` draws the run's
    remount, line phases and broadband noise.  ``background=False`` (and ``levels=None``): the
    gear signal through the path alone (the reference runs)."""
    c = len(st.names)
    rm = st.remount
    k = len(path.freq_hz)
    run_path = path.with_changes(freq_scale=1.0 + rm.freq * rng.uniform(-1.0, 1.0, k),
                                 damping_scale=1.0 + rm.damping * rng.uniform(-1.0, 1.0, k))
    remount_gain = 10.0 ** (rm.gain_db * rng.uniform(-1.0, 1.0, c) / 20.0)
    acc = path_response(forces, run_path, fs_internal_hz)
    out = antialias_decimate(acc, factor, taps)[:, first // factor: first // factor + n]
    if out.shape[-1] != n:
        raise ValueError(f"sensor_signals: {out.shape[-1]} output samples simulated, {n} needed")
    if background and levels is not None:
        j = st.background.jitter_db
        n_lines = len(levels.line_rms)
        gains = 10.0 ** (j * rng.uniform(-1.0, 1.0, (n_lines + 1, c)) / 20.0)
        if n_lines:
            from .background import ShaftLine

            lines = [ShaftLine(ln.shaft, ln.order, rms) for ln, rms in
                     zip(st.background.lines, levels.line_rms, strict=True)]
            out = out + shaft_lines(lines, theta, c, rng, gains[:n_lines])
        if any(v > 0 for v in levels.broadband_rms):
            import scipy.signal

            fs_out = fs_internal_hz / factor
            f = np.fft.rfftfreq(n, 1.0 / fs_out)
            aa = np.abs(scipy.signal.freqz(taps, worN=f, fs=fs_internal_hz)[1])  # the analyser's filter
            out = out + broadband(run_path, fs_out, n, np.asarray(levels.broadband_rms) * gains[-1], rng,
                                  impact_rate_hz=st.background.impact_rate_hz, response=aa)
    return out * (remount_gain * np.asarray(st.gain))[:, None]


def reference_levels(st: SensorSettings, ref_rms: np.ndarray) -> tuple[tuple, tuple]:
    """Absolute broadband and line levels from the settings and the healthy reference RMS of
    the gear signal at each sensor ``ref_rms [C]`` (``relative: true``), or as given."""
    scale = np.asarray(ref_rms, dtype=float) if st.relative else np.ones(len(st.names))
    bg = st.background
    bb = tuple(float(v) for v in (np.asarray(bg.broadband_rms) * scale)) if bg.broadband_rms else (0.0,) * len(st.names)
    lines = tuple(tuple(float(v) for v in np.asarray(ln.rms) * scale) for ln in bg.lines)
    if not all(math.isfinite(v) for v in bb):
        raise ValueError("data.sensors.background: a relative level needs a finite healthy reference")
    return bb, lines
