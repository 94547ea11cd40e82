"""The plan of a simulated dataset (:mod:`gearnet.physics.dataset.generator`): its runs, each on one
physical gear set (unit) of its class, and the tasks that batch them.

* :class:`RunSpec` - one realisation: class, unit, operating point, start angle, noise seed, gear
  tooth alignment, runout.
* :func:`build_plan` - every run of the dataset from ``seed`` (``numpy.random.SeedSequence``: one
  child per class, one grandchild per run; the units' deviations from their own sequences,
  :meth:`GeneratorConfig.unit_deviations`).
* :func:`snap_speed_rpm` - the linear mesh's whole-step speeds.
* :class:`UnitModels` - the contact model of each (class, unit).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..contact.model import ContactModel, with_deviations

#: the generator's validated settings (:class:`gearnet.physics.dataset.generator.GeneratorConfig`; not
#: imported here: generator.py imports this module)
GeneratorConfig = Any

__all__ = ["RunSpec", "UnitModels", "build_plan", "snap_speed_rpm"]


@dataclass(frozen=True)
class RunSpec:
    """One realisation: class, operating point, initial angle, noise seed, segment count,
    eccentricity (amplitude m, phase rad) of pinion and gear, its unit (index within the class,
    and ``unit_id`` over the dataset) and the gear tooth that meets pinion tooth 0 at mesh 0."""

    run_id: int
    label: int
    speed_rpm: float
    load_nm: float
    phase_rad: float
    noise_seed: int
    n_segments: int
    ecc: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    unit: int = 0
    unit_id: int = 0
    gear_offset: int = 0


def snap_speed_rpm(speed_rpm: float, fs_solver_hz: float) -> float:
    """The speed nearest ``speed_rpm`` at which a revolution is a whole number of solver steps
    (``fs_solver_hz * 60 / speed`` an integer), so that :class:`FastSolver` can use its periodic
    path.  Moves the speed by at most half a step per revolution (1e-4 of it at 1200 rpm)."""
    steps = max(1, round(fs_solver_hz * 60.0 / speed_rpm))
    return fs_solver_hz * 60.0 / steps


def build_plan(cfg: GeneratorConfig) -> list[RunSpec]:
    """Runs in class order; each class gets ``ceil(segments_per_class / segments_per_run)``,
    shared out among its ``units_per_class`` units in consecutive blocks (sizes differing by at
    most one).  A run's eccentricities are its unit's runout (fixed per gear); the gear's phase
    moves with the run's gear tooth at mesh 0 (U{0..z2-1}, so the pinion tooth / gear tooth
    alignment differs from run to run, as on a rig that is stopped and started).

    Jittered speeds are snapped to a whole number of solver steps per revolution
    (:func:`snap_speed_rpm`, <= 1e-4 of the speed at the defaults); the nominal speed is kept."""
    spr = cfg.segments_per_run
    per_class = -(-cfg.segments_per_class // spr)
    units = cfg.units_per_class
    z2 = cfg.pair().teeth_gear
    root = np.random.SeedSequence(cfg.seed)
    runs = []
    for label, class_ss in enumerate(root.spawn(len(cfg.class_names))):
        left = cfg.segments_per_class
        devs = [cfg.unit_deviations(label, u) for u in range(units)]
        for i, run_ss in enumerate(class_ss.spawn(per_class)):
            rng = np.random.default_rng(run_ss)
            phase = float(rng.uniform(0.0, 2 * np.pi))
            speed = cfg.speed_rpm * (1.0 + cfg.speed_jitter * float(rng.uniform(-1.0, 1.0)))
            if cfg.speed_jitter > 0 and cfg.contact.mesh == "linear":
                speed = snap_speed_rpm(speed, cfg.fs_internal_hz * cfg.substeps)
            load = cfg.load_nm * (1.0 + cfg.load_jitter * float(rng.uniform(-1.0, 1.0)))
            noise_seed = int(rng.integers(0, 2**63 - 1))
            gear_offset = int(rng.integers(0, z2))
            unit = i * units // per_class
            dv = devs[unit]
            ecc = (dv.pinion.runout_m, dv.pinion.runout_phase_rad, dv.gear.runout_m,
                   float(np.mod(dv.gear.runout_phase_rad + 2 * np.pi * gear_offset / z2, 2 * np.pi)))
            n = min(spr, left)
            left -= n
            runs.append(RunSpec(len(runs), label, speed, load, phase, noise_seed, n, ecc, unit,
                                label * units + unit, gear_offset))
    return runs


def _tasks(cfg: GeneratorConfig, plan: list[RunSpec]) -> list[list[RunSpec]]:
    """Consecutive runs sharing class, unit and (linear mesh) speed, in chunks of at most
    ``batch_runs``."""
    tasks: list[list[RunSpec]] = []
    for run in plan:
        last = tasks[-1] if tasks else None
        same_speed = cfg.contact.mesh == "contact" or (last and last[0].speed_rpm == run.speed_rpm)
        if (last and last[0].label == run.label and last[0].unit == run.unit and same_speed
                and len(last) < cfg.batch_runs):
            last.append(run)
        else:
            tasks.append([run])
    return tasks


class UnitModels:
    """The contact model of each (class, unit), ``models(label, unit)``: the class's tables on
    perfect gears (``perfect``, one :class:`ContactModel` per class) with the unit's deviations
    added when first asked for (the last 8 kept)."""

    def __init__(self, cfg: GeneratorConfig, perfect: list[ContactModel]) -> None:
        self.cfg, self.perfect, self.cache = cfg, perfect, {}

    def __call__(self, label: int, unit: int) -> ContactModel:
        base = self.perfect[label]
        if self.cfg.iso_grade is None:
            return base
        key = (label, unit)
        if key not in self.cache:
            if len(self.cache) >= 8:
                self.cache.pop(next(iter(self.cache)))
            tables = with_deviations(base.tables, self.cfg.unit_deviations(label, unit))
            self.cache[key] = ContactModel(base.model, tables, base.drive)
        return self.cache[key]
