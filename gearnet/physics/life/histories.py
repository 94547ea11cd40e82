"""The plan of a set of degradation histories (``data=histories``): physical gear sets (units)
inspected every ``inspection_h`` hours of operation, each healthy until its fault initiates and
then growing by its damage law (:mod:`.growth`) until failure.

* :class:`HistorySettings` - the validated ``data`` settings of a history set.
* :func:`plan_histories` - every unit's fault mode, initiation and failure time, and every
  inspection's time, load, speed, true severity and remaining life (:class:`Inspection`), drawn
  from ``seed`` through ``numpy.random.SeedSequence`` (one child per unit), so a unit's history
  does not depend on how many units there are.

Timeline of a unit (hours of operation from the start of service):

1. The baseline: no fault initiates before ``initiation.min_h`` (the unit's first
   ``monitor.baseline_inspections`` are taken from there).
2. Initiation at ``min_h + Weibull(shape, scale_h)`` (two-parameter Weibull: the usual model of
   the scatter of gear fatigue lives; its shape 2 and scale are stated choices).  A share
   ``censored_fraction`` of the units never initiates: they stay healthy to the horizon, so that
   false alarms can be counted on whole healthy lives.
3. Growth, inspection interval by interval: the load and speed of inspection ``k`` (the
   profile's mean with uniform jitter) hold until inspection ``k + 1``, and the damage grows over
   the part of the interval after initiation at that load.
4. Failure at the critical size (crack: the tooth breaks; spall: 4 % of the flank; wear: through
   the case), found inside its interval.  The history then ends with one inspection *at* the
   failure (true severity 1, ``rul_h`` 0; for a crack the broken tooth), and no later one.

The modes: ``crack`` (root crack, then the broken tooth), ``pitting`` (one growing spall) and
``wear`` (Archard wear after a change of lubrication regime).  The chipped tooth is not among
them: a chip is an event, not a damage that grows with cycles.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import check_number
from ..mesh.geometry import GearPair
from .growth import (
    ArchardWear,
    ParisLaw,
    SpallGrowth,
    active_flank_area_m2,
    archard_root_wear_m_per_cycle,
    critical_crack_depth_m,
    grow_crack,
    nominal_root_stress_pa,
    pinion_contact_stress_pa,
    root_chord_m,
    spall_depth_m,
)

__all__ = ["HISTORY_KEY", "HISTORY_MODES", "HISTORY_CLASSES", "HistorySettings", "Inspection", "UnitHistory",
           "plan_histories"]

#: spawn key of the histories' unit streams: SeedSequence(seed, spawn_key=(HISTORY_KEY, unit))
HISTORY_KEY = 0x4C494645  # "LIFE"
HISTORY_MODES = ("crack", "pitting", "wear")
#: the class names of a history store, in label order (a crack's failure is the broken tooth)
HISTORY_CLASSES = ("healthy", "broken", "crack", "pitting", "wear")


@dataclass(frozen=True)
class HistorySettings:
    """Validated settings of a history set (SI units; times in hours of operation).

    Parameters
    ----------
    units : int
        Physical gear sets, each with its own ISO 1328 deviations.
    modes : tuple of str
        Fault modes of the units that fail, assigned in turn (of :data:`HISTORY_MODES`).
    censored_fraction : float
        Share of the units that never initiate a fault (rounded to a whole number of units).
    inspection_h : float
        Hours of operation between inspections.
    horizon_h : float
        End of observation: no inspection after it.
    initiation_min_h, initiation_shape, initiation_scale_h : float
        Initiation at ``initiation_min_h + Weibull(initiation_shape, initiation_scale_h)``.
    load_nm, load_jitter, speed_rpm, speed_jitter : float
        The load and speed profile: per inspection interval ``x (1 + jitter U(-1, 1))``.
    crack, spall, wear
        The damage laws (:class:`ParisLaw`, :class:`SpallGrowth`, :class:`ArchardWear`).
    case_depth_m : float
        The pinion's hardened case [m] (wear fails through it unless ``wear.failure_depth_m``).
    seed : int
        The plan's seed.
    """

    units: int = 24
    modes: tuple[str, ...] = HISTORY_MODES
    censored_fraction: float = 0.25
    inspection_h: float = 0.1
    horizon_h: float = 4.5
    initiation_min_h: float = 1.0
    initiation_shape: float = 2.0
    initiation_scale_h: float = 1.5
    load_nm: float = 69.6
    load_jitter: float = 0.1
    speed_rpm: float = 1200.0
    speed_jitter: float = 0.005
    crack: ParisLaw = ParisLaw()
    spall: SpallGrowth = SpallGrowth()
    wear: ArchardWear = ArchardWear()
    case_depth_m: float = 0.48e-3
    seed: int = 0

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], *, case_depth_m: float, seed: int) -> HistorySettings:
        """The settings of a ``data`` config section of kind ``histories`` (the keys of
        ``configs/data/histories.yaml``); a ``ValueError`` naming the first bad key."""
        d = dict(data)
        units = int(check_number("data", "units", d.get("units"), lo=2, integer=True,
                                 what=" (gear sets; the monitor tests on units never seen in training)"))
        modes = tuple(d.get("modes") or ())
        bad = [m for m in modes if m not in HISTORY_MODES]
        if not modes or bad:
            raise ValueError(f"data.modes = {list(modes)!r}: expected a non-empty list of {list(HISTORY_MODES)}")
        cens = check_number("data", "censored_fraction", d.get("censored_fraction", 0.25), lo=0.0, hi=1.0,
                            hi_open=True)
        insp = check_number("data", "inspection_h", d.get("inspection_h"), lo=0.0, lo_open=True)
        horizon = check_number("data", "horizon_h", d.get("horizon_h"), lo=insp)
        ini = dict(d.get("initiation") or {})
        unknown = sorted(set(ini) - {"min_h", "weibull_shape", "weibull_scale_h"})
        if unknown:
            raise ValueError(f"data.initiation: unknown key(s) {unknown}: expected min_h, weibull_shape, "
                             f"weibull_scale_h")
        life = dict(d.get("life") or {})
        unknown = sorted(set(life) - {"crack", "spall", "wear"})
        if unknown:
            raise ValueError(f"data.life: unknown key(s) {unknown}: expected crack, spall, wear")
        laws = {}
        for key, law in (("crack", ParisLaw), ("spall", SpallGrowth), ("wear", ArchardWear)):
            given = dict(life.get(key) or {})
            names = {f.name for f in dataclasses.fields(law)}
            extra = sorted(set(given) - names)
            if extra:
                raise ValueError(f"data.life.{key}: unknown key(s) {extra}: expected {sorted(names)}")
            laws[key] = law(**given)
        out = cls(units=units, modes=modes, censored_fraction=float(cens), inspection_h=float(insp),
                  horizon_h=float(horizon),
                  initiation_min_h=float(check_number("data.initiation", "min_h", ini.get("min_h", 1.0), lo=0.0)),
                  initiation_shape=float(check_number("data.initiation", "weibull_shape",
                                                      ini.get("weibull_shape", 2.0), lo=0.0, lo_open=True)),
                  initiation_scale_h=float(check_number("data.initiation", "weibull_scale_h",
                                                        ini.get("weibull_scale_h", 1.5), lo=0.0, lo_open=True)),
                  load_nm=float(check_number("data", "load_nm", d.get("load_nm"), lo=0.0, lo_open=True)),
                  load_jitter=float(check_number("data", "load_jitter", d.get("load_jitter", 0.0), lo=0.0,
                                                 hi=1.0, hi_open=True)),
                  speed_rpm=float(check_number("data", "speed_rpm", d.get("speed_rpm"), lo=0.0, lo_open=True)),
                  speed_jitter=float(check_number("data", "speed_jitter", d.get("speed_jitter", 0.0), lo=0.0,
                                                  hi=1.0, hi_open=True)),
                  crack=laws["crack"], spall=laws["spall"], wear=laws["wear"],
                  case_depth_m=float(case_depth_m), seed=int(seed))
        if out.n_failing == 0:
            raise ValueError(f"data.censored_fraction = {cens:g} with data.units = {units}: no unit fails; "
                             f"expected a share that leaves at least one failing unit")
        return out

    @property
    def n_censored(self) -> int:
        """Units that never initiate a fault."""
        return int(round(self.censored_fraction * self.units))

    @property
    def n_failing(self) -> int:
        """Units whose fault initiates (they fail unless their failure lies beyond the horizon)."""
        return self.units - self.n_censored


@dataclass(frozen=True)
class Inspection:
    """One inspection of one unit: a recording to simulate, and its truth."""

    unit: int
    index: int
    """The inspection's index within its unit (0 = first)."""
    time_h: float
    load_nm: float
    speed_rpm: float
    class_name: str
    """What the unit is at this inspection: ``healthy`` before initiation, then its mode
    (``broken`` at a crack's failure)."""
    fault_params: dict
    """Severity overrides of :func:`~gearnet.physics.mesh.faults.make_fault` for ``class_name``."""
    size: float
    """The damage in SI units: crack depth [m], spall area [m^2], wear depth [m]; 0 healthy."""
    true_severity: float
    """``size / size at failure``: 0 healthy, 1 at failure."""
    rul_h: float
    """True remaining life [h] (NaN for a unit that never initiates)."""
    failure_h: float
    """The unit's failure time [h] (NaN for a unit that never initiates)."""
    censored: bool
    """True when the unit's failure (if any) lies beyond the horizon."""


@dataclass(frozen=True)
class UnitHistory:
    """One unit's life: its mode (None: never initiates), initiation and failure times [h], the
    damage at failure (SI) and its inspections in time order."""

    unit: int
    mode: str | None
    initiation_h: float
    failure_h: float
    failure_size: float
    inspections: tuple[Inspection, ...]

    @property
    def censored(self) -> bool:
        """No failure observed by the horizon."""
        return not self.inspections or not math.isfinite(self.failure_h) or self.inspections[-1].rul_h != 0.0


def _fault_params(mode: str, size: float, pair: GearPair, st: HistorySettings, failed: bool) -> tuple[str, dict]:
    """The class name and fault overrides of a damage ``size`` of ``mode``."""
    if mode == "crack":
        if failed:
            return "broken", {"loss_fraction": 1.0, "loss_mode": "height"}
        return "crack", {"depth_m": size}
    if mode == "pitting":
        return "pitting", {"count": 1, "radius_m": math.sqrt(size / math.pi),
                           "depth_m": spall_depth_m(pair, st.load_nm)}
    return "wear", {"depth_m": size, "distribution": "archard"}


class _Growth:
    """One mode's damage law on a unit: initial and failure size, and growth over an interval."""

    def __init__(self, mode: str, pair: GearPair, st: HistorySettings) -> None:
        self.mode, self.pair, self.st = mode, pair, st
        self.chord = root_chord_m(pair)
        if mode == "crack":
            self.initial = st.crack.initial_depth_m
        elif mode == "pitting":
            self.initial = math.pi * (st.spall.initial_diameter_m / 2.0) ** 2
            self.fail = st.spall.failure_flank_fraction * active_flank_area_m2(pair)
            ref = st.spall.reference_stress_pa
            self.sigma_ref = pinion_contact_stress_pa(pair, st.load_nm) if ref is None else ref
        else:
            self.initial = 0.0
            self.fail = st.wear.failure_depth_m if st.wear.failure_depth_m is not None else st.case_depth_m

    def failure_size(self, load_nm: float) -> float:
        """The size at failure under ``load_nm`` (a crack's critical depth depends on the load)."""
        if self.mode == "crack":
            return critical_crack_depth_m(nominal_root_stress_pa(self.pair, load_nm), self.chord, self.st.crack)
        return self.fail

    def grow(self, size: float, hours: float, load_nm: float, speed_rpm: float) -> tuple[float, float]:
        """``(size after, hours used)``: ``hours`` unless failure came first (size = failure)."""
        cycles = hours * speed_rpm * 60.0
        fail = self.failure_size(load_nm)
        if size >= fail:
            return fail, 0.0
        if self.mode == "crack":
            a, used = grow_crack(size, cycles, nominal_root_stress_pa(self.pair, load_nm), self.chord,
                                 self.st.crack, stop_m=fail)
            return a, used / (speed_rpm * 60.0)
        if self.mode == "pitting":
            sp = self.st.spall
            ratio = pinion_contact_stress_pa(self.pair, load_nm) / self.sigma_ref
            rate = sp.rate_per_cycle * ratio**sp.stress_exponent
            need = math.log(fail / size) / rate
        else:
            rate = archard_root_wear_m_per_cycle(self.pair, load_nm, speed_rpm, self.st.wear)
            need = (fail - size) / rate
        if need <= cycles:
            return fail, need / (speed_rpm * 60.0)
        return (size * math.exp(rate * cycles) if self.mode == "pitting" else size + rate * cycles), hours


def _unit_modes(st: HistorySettings, rng: np.random.Generator) -> list[str | None]:
    """Each unit's mode (None: censored): the failing units take the modes in turn, then the
    list is shuffled with the plan's generator."""
    modes: list[str | None] = [st.modes[i % len(st.modes)] for i in range(st.n_failing)]
    modes += [None] * st.n_censored
    order = rng.permutation(st.units)
    return [modes[i] for i in order]


def plan_histories(st: HistorySettings, pair: GearPair | None = None) -> list[UnitHistory]:
    """Every unit's history (:class:`UnitHistory`), in unit order.

    Parameters
    ----------
    st : HistorySettings
        The validated settings.
    pair : GearPair, optional
        The gear pair (default :class:`GearPair`).

    Returns
    -------
    list of UnitHistory
    """
    pair = GearPair() if pair is None else pair
    root = np.random.SeedSequence(st.seed, spawn_key=(HISTORY_KEY,))
    modes = _unit_modes(st, np.random.default_rng(root.spawn(1)[0]))
    n_max = int(math.floor(st.horizon_h / st.inspection_h + 1e-9)) + 1
    out = []
    for u, mode in enumerate(modes):
        rng = np.random.default_rng(np.random.SeedSequence(st.seed, spawn_key=(HISTORY_KEY, 1, u)))
        loads = st.load_nm * (1.0 + st.load_jitter * rng.uniform(-1.0, 1.0, n_max))
        speeds = st.speed_rpm * (1.0 + st.speed_jitter * rng.uniform(-1.0, 1.0, n_max))
        t_init = st.initiation_min_h + st.initiation_scale_h * float(rng.weibull(st.initiation_shape))
        out.append(_one_unit(u, mode, t_init, loads, speeds, pair, st))
    return out


def _one_unit(u: int, mode: str | None, t_init: float, loads: np.ndarray, speeds: np.ndarray,
              pair: GearPair, st: HistorySettings) -> UnitHistory:
    """One unit's inspections: growth interval by interval until failure or the horizon (the
    damage keeps growing past the horizon, with the last interval's profile, to find the true
    failure time of a unit whose failure is not observed)."""
    dt = st.inspection_h
    n_max = loads.size
    if mode is None:
        insp = tuple(Inspection(u, k, k * dt, float(loads[k]), float(speeds[k]), "healthy", {}, 0.0, 0.0,
                                math.nan, math.nan, True) for k in range(n_max))
        return UnitHistory(u, None, math.inf, math.nan, math.nan, insp)
    growth = _Growth(mode, pair, st)
    sizes, t_fail, fail_size, size = [], math.nan, math.nan, None
    k = 0
    while True:
        t_k = k * dt
        sizes.append(0.0 if size is None else size)
        load, speed = float(loads[min(k, n_max - 1)]), float(speeds[min(k, n_max - 1)])
        start = max(t_k, t_init)
        if start < t_k + dt:
            if size is None:
                size = growth.initial
            size, used = growth.grow(size, t_k + dt - start, load, speed)
            if used < t_k + dt - start - 1e-12 or size >= growth.failure_size(load):
                t_fail, fail_size = start + used, size
                break
        k += 1
        if k > 100 * n_max:  # pragma: no cover - a law that never fails within 100 horizons
            break
    records = []
    censored = not (t_fail <= st.horizon_h)
    for j, s in enumerate(sizes):
        t = j * dt
        if t > st.horizon_h + 1e-9 or t >= t_fail:
            break
        name, params = ("healthy", {}) if s == 0.0 and t < t_init else _fault_params(mode, s, pair, st, False)
        records.append(Inspection(u, j, t, float(loads[min(j, n_max - 1)]), float(speeds[min(j, n_max - 1)]), name,
                                  params, s, s / fail_size, t_fail - t, t_fail, censored))
    if not censored:
        j = len(records)
        kf = min(int(t_fail // dt), n_max - 1)
        name, params = _fault_params(mode, fail_size, pair, st, True)
        records.append(Inspection(u, j, t_fail, float(loads[kf]), float(speeds[kf]), name, params, fail_size, 1.0,
                                  0.0, t_fail, False))
    return UnitHistory(u, mode, t_init, t_fail, fail_size, tuple(records))
