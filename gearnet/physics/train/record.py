"""Sensors on a gear train: housing channels from every bearing's force, a tachometer on any shaft.

:func:`record_train` simulates one run of a train with the fast path and reads it as an installation
would: the force each gear's bearing puts on the housing (``k_r y + c_r y'`` along its mesh's line
of action, :meth:`TrainModel.bearing_forces`) drives the transmission path
(:class:`~gearnet.physics.sensing.acquisition.StructuralPath`, one input per bearing,
:func:`bearing_inputs` names them) at the internal rate; its sensor readings are anti-alias
filtered and decimated to ``fs_hz``; a tachometer on shaft ``tacho_shaft`` gives the times of its
``pulses_per_rev`` marks per revolution (:func:`~gearnet.physics.sensing.acquisition.tachometer_pulses`
on the shaft's true angle).  The channels and pulses are what the TSA and the gear metrics per shaft
(:func:`gearnet.features.shafts.compute_shaft_metrics`) read from a recording
(tests/test_gear_train.py).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..sensing.acquisition import StructuralPath, antialias_decimate, path_response, tachometer_pulses
from .fast import simulate_train_batch
from .model import TrainModel

__all__ = ["TrainRecording", "bearing_inputs", "record_train"]


class TrainRecording(NamedTuple):
    """One recorded run of a train (:func:`record_train`)."""

    channels: np.ndarray
    """The path's sensor readings (m/s^2), ``[C, n]`` at ``fs_hz``."""
    fs_hz: float
    """Sampling rate [Hz]."""
    tacho_s: np.ndarray
    """The tachometer's pulse times [s from the first sample]: those inside the record and the
    nearest one on either side."""
    tacho_shaft: int
    """The shaft the tachometer sits on (0: input)."""
    pulses_per_rev: int
    """Tachometer pulses per revolution of its shaft."""
    shaft_hz: np.ndarray
    """Each shaft's nominal speed [Hz], input first."""


def bearing_inputs(tm: TrainModel) -> tuple[str, ...]:
    """Names of the path's inputs for ``tm``: ``stage<k>_pinion_bearing``, ``stage<k>_gear_bearing``
    for every stage (``k`` from 1), in the order of :meth:`TrainModel.bearing_forces`."""
    return tuple(f"stage{k + 1}_{m}_bearing" for k in range(tm.n_stages) for m in ("pinion", "gear"))


def record_train(tm: TrainModel, path: StructuralPath, *, speed_rpm: float, load_nm: float, fs_hz: float,
                 n_samples: int, factor: int = 4, settle_s: float = 0.25, phase_rad: float = 0.0,
                 tacho_shaft: int = 0, pulses_per_rev: int = 1, substeps: int | None = None, ecc=None,
                 gear_offset=None) -> TrainRecording:
    """Simulate one run of ``tm`` (its static start, ``settle_s`` discarded) and record it.

    ``path``: the housing, one input per bearing (:func:`bearing_inputs`); ``fs_hz`` the output
    rate, ``factor`` the internal steps per output sample (the fast path at ``fs_hz * factor``,
    ``substeps`` per step: default :meth:`TrainModel.substeps_for` that rate); ``tacho_shaft`` (0 to
    ``N``) and ``pulses_per_rev``: the tachometer.  Raises ``ValueError`` for a path whose inputs
    are not the train's bearings, a shaft that does not exist or a pulse count below 1."""
    if path.inputs != bearing_inputs(tm):
        raise ValueError(f"record_train: the path's inputs {list(path.inputs)} are not the train's bearings "
                         f"{list(bearing_inputs(tm))}")
    if isinstance(tacho_shaft, bool) or not isinstance(tacho_shaft, (int, np.integer)) \
            or not 0 <= tacho_shaft <= tm.n_stages:
        raise ValueError(f"tacho_shaft = {tacho_shaft!r}: expected a shaft 0..{tm.n_stages} (0: input)")
    if isinstance(pulses_per_rev, bool) or not isinstance(pulses_per_rev, (int, np.integer)) or pulses_per_rev < 1:
        raise ValueError(f"pulses_per_rev = {pulses_per_rev!r}: expected an integer >= 1")
    fs_int = fs_hz * factor
    sub = tm.substeps_for(fs_int) if substeps is None else substeps
    f_in = speed_rpm / 60.0
    shaft_hz = f_in * tm.speeds
    # one tachometer-shaft revolution either side (its pulses around the record), whole output samples
    pad = int(math.ceil(fs_hz / shaft_hz[tacho_shaft] / pulses_per_rev)) + 1
    first = int(math.ceil(settle_s * fs_hz)) + pad
    n_out = first + n_samples + pad
    nb = 2 * tm.n_stages
    dofs = tuple(range(nb)) + tuple(tm.n_dof + i for i in range(nb))
    run = simulate_train_batch(tm, speed_rpm=speed_rpm, load_nm=load_nm, phase_rad=[phase_rad], fs_hz=fs_int,
                               n_steps=n_out * factor, substeps=sub, ecc=ecc, gear_offset=gear_offset,
                               angles=(0, factor, n_out), dofs=dofs)
    d = run.dofs[0]  # [steps, 2 nb]: the bearings' deflections, then their rates
    forces = (tm.kr * d[:, :nb] + tm.cr * d[:, nb:]).T
    acc = path_response(forces, path, fs_int)
    channels = antialias_decimate(acc, factor)[:, first:first + n_samples]
    t = np.arange(n_out) / fs_hz
    omega = 2.0 * math.pi * f_in
    theta = tm.speeds[tacho_shaft] * (phase_rad + omega * t) + run.angles[0, :, tacho_shaft]
    pulses = tachometer_pulses(theta, 0.0, 1.0 / fs_hz, pulses_per_rev) - first / fs_hz
    t_end = (n_samples - 1) / fs_hz
    inside = np.flatnonzero((pulses >= 0.0) & (pulses <= t_end))
    lo = max(inside[0] - 1, 0) if inside.size else 0
    hi = min(inside[-1] + 2, pulses.size) if inside.size else 0
    return TrainRecording(channels=np.ascontiguousarray(channels), fs_hz=float(fs_hz), tacho_s=pulses[lo:hi],
                          tacho_shaft=int(tacho_shaft), pulses_per_rev=int(pulses_per_rev), shaft_hz=shaft_hz)
