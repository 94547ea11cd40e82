"""What every run of a simulated dataset shares: its tables, solver, settling time and anti-alias
filter (:func:`simulation_context`, built once per worker process), and where a run's segments
start (:func:`run_timing`).  Used by :mod:`gearnet.physics.dataset.generator`."""

from __future__ import annotations

import json
import math
from typing import Any, NamedTuple

import numpy as np

from ..dynamics.fast import FastSolver
from ..sensing.acquisition import design_antialias_fir
from .plan import UnitModels
from .settings import GeneratorConfig

__all__ = ["SimulationContext", "run_timing", "simulation_context"]

_WORKER_CACHE: dict = {}


class SimulationContext(NamedTuple):
    """What every run of a dataset shares (:func:`simulation_context`), built once per worker."""

    tables: list
    """Per class, the linear mesh's stiffness table (``mesh=linear``) or the contact tables."""
    solver: Any
    """The linear mesh's :class:`~gearnet.physics.dynamics.fast.FastSolver`, or
    :class:`~gearnet.physics.dataset.plan.UnitModels` (``solver(label, unit)``: the contact model
    of a class on one gear set)."""
    settle_s: float
    """Start-up time simulated and discarded before recording [s]."""
    taps: np.ndarray
    """The triangle-weighted anti-alias FIR of the decimation."""


def simulation_context(cfg: GeneratorConfig) -> SimulationContext:
    """The tables, solver, settling time and anti-alias filter of ``cfg``'s dataset, cached per
    process (a worker builds them once for all its runs).

    Parameters
    ----------
    cfg : GeneratorConfig
        The dataset's settings.

    Returns
    -------
    SimulationContext
    """
    key = (cfg.physics, tuple(sorted(cfg.gear.items())), cfg.class_names,
           tuple(json.dumps(p, sort_keys=True) for p in cfg.class_params),
           cfg.stiffness_points_per_rev, cfg.fs_internal_hz, cfg.substeps,
           cfg.settle_time_constants, cfg.contact, cfg.drive, cfg.seed, cfg.iso_grade,
           cfg.units_per_class, cfg.sensors, cfg.oversample)
    if key not in _WORKER_CACHE:
        tables = cfg.tables()
        if cfg.contact.mesh == "linear":
            model = cfg.model()
            k_max = 1.05 * max(t.k_max for t in tables)
            solver = FastSolver(model, cfg.fs_internal_hz * cfg.substeps, k_max)
        else:
            solver = UnitModels(cfg, cfg.contact_models())
        _WORKER_CACHE.clear()
        _WORKER_CACHE[key] = SimulationContext(tables, solver, cfg.settle_s(tables),
                                               design_antialias_fir(cfg.oversample, triangle=True))
    return _WORKER_CACHE[key]


def run_timing(cfg: GeneratorConfig) -> tuple[int, int]:
    """``(n_settle, pad)`` in internal steps: segment j of a run starts at step
    ``n_settle + oversample * segment_samples * j`` (time 0 = the run's static start); ``pad``
    is the FIR support simulated on each side.

    Parameters
    ----------
    cfg : GeneratorConfig
        The dataset's settings.

    Returns
    -------
    tuple of int
        ``(n_settle, pad)`` [internal steps], both whole multiples of ``cfg.oversample``.
    """
    _, _, settle_s, taps = simulation_context(cfg)
    q = cfg.oversample
    pad = -(-len(taps) // q) * q  # FIR support on each side, whole output samples
    return max(pad + q, -(-int(math.ceil(settle_s * cfg.fs_internal_hz)) // q) * q), pad
