"""Compiled, batched fast path of the gear train (:mod:`gearnet.physics.train.model`): its entry
point, tables and parameters here, the numba kernel in :mod:`gearnet.physics.train.kernel`.

The same equations as :meth:`TrainModel.rhs`, on each mesh's C2 spline coefficients (the single
pair's fast-path pieces, :func:`gearnet.physics.contact.fast.piece_minima`), integrated with the
fixed-step Dormand-Prince 5(4) pair, ``substeps`` steps per internal sample, up to 8 runs side
by side, a step across which a run's contact status changes halved down to ``event_depth``
levels (as the single pair's fast path).  Accuracy and speed: docs/physics.md, "Gear trains";
``make bench BENCH=train``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..contact.fast import _kernel_tables
from ..contact.kernel import _LW
from .kernel import _HASECC, _N_MP, _integrate
from .model import TrainModel

__all__ = ["TrainRun", "simulate_train_batch", "train_kernel_signatures"]


class TrainRun(NamedTuple):
    """What :func:`simulate_train_batch` returns; the outputs not asked for are None."""

    pinion_y: np.ndarray
    """The input pinion's displacement along its line of action [m], ``[R, n]``."""
    states: np.ndarray | None
    """Every state at every recorded step, ``[R, n, n_state]`` (``states=True``)."""
    angles: np.ndarray | None
    """Each shaft's ``u`` [rad] at the steps ``angles`` names, ``[R, count, shafts]``."""
    dofs: np.ndarray | None
    """The states ``dofs`` names at every recorded step, ``[R, n, len(dofs)]``."""


def train_kernel_signatures() -> list:
    """numba's signatures of the train's integration kernel compiled (or loaded) in this process."""
    return list(_integrate.signatures)


def _tables(tm: TrainModel):
    """Every mesh's pieces stacked (padded to the longest table), each mesh's rows (its z1 pinion
    rows, then its z2 gear rows, as rows of the stacks) and the stack offsets."""
    tps, tgs, rows, n_pieces = [], [], [], []
    p_off = g_off = 0
    for cm in tm.meshes:
        tp, tg = _kernel_tables(cm.tables)
        tps.append(tp)
        tgs.append(tg)
        n_pieces.append(tp.shape[1])
        gear = cm.tables.row_of_gear_tooth[np.arange(cm.z2) % cm.tables.z2]
        rows.append(np.concatenate([cm.tables.row_of_tooth + p_off, gear + g_off]))
        p_off += tp.shape[0]
        g_off += tg.shape[0]
    npc = max(n_pieces)
    tp_all = np.zeros((p_off, npc, 9))
    tg_all = np.zeros((g_off, npc, 5))
    p_off = g_off = 0
    for tp, tg in zip(tps, tgs, strict=True):
        tp_all[p_off:p_off + tp.shape[0], :tp.shape[1]] = tp
        tg_all[g_off:g_off + tg.shape[0], :tg.shape[1]] = tg
        p_off += tp.shape[0]
        g_off += tg.shape[0]
    return tp_all, tg_all, np.ascontiguousarray(np.concatenate(rows), dtype=np.int64), n_pieces


def _params(tm: TrainModel, n_pieces, has_ecc) -> tuple[np.ndarray, np.ndarray]:
    """``(P, MP)``: the global and per-mesh parameter vectors in the order of the kernel's indices."""
    d = tm.drive
    p = np.array([tm.n_stages, tm.n_dof, tm.kc, tm.cc, d.kp, d.ki, d.inv_tau, d.limit_nm, d.integrate,
                  1.0 / tm.speeds[-1]], dtype=float)
    mp = np.zeros((tm.n_stages, _N_MP))
    r0 = 0
    for k, cm in enumerate(tm.meshes):
        tb = cm.tables
        pitch = 2.0 * math.pi / tb.z1
        mp[k] = [cm.rb1, cm.rb2, cm.ratio, 1.0 / cm.ratio, cm.mu, tb.psi0, tb.psi_end, 1.0 / tb.dpsi, tb.dpsi,
                 pitch, 1.0 / pitch, tb.k_back, tb.backlash_m, float(math.ceil((tb.psi_end - tb.psi0) / pitch)),
                 float(tb.z1), float(cm.z2), tm.speeds[k], tm.mesh_phase[k], float(r0), float(n_pieces[k] - 1),
                 1.0 if has_ecc[k] else 0.0]
        r0 += tb.z1 + cm.z2
    assert mp.shape[1] == _HASECC + 1
    return p, mp


def simulate_train_batch(tm: TrainModel, *, speed_rpm, load_nm, phase_rad, fs_hz: float, n_steps: int,
                         record_from: int = 0, substeps: int = 1, ecc=None, gear_offset=None,
                         x0: np.ndarray | None = None, states: bool = False, event_depth: int = 8,
                         lanes: int = 8, angles: tuple[int, int, int] | None = None,
                         dofs: tuple[int, ...] = ()) -> TrainRun:
    """Simulate R runs of one train for ``n_steps`` samples at ``fs_hz``; each run from its own
    static state (:meth:`TrainModel.static_state`) unless ``x0 [R, n_state]`` is given.

    ``speed_rpm`` (the input shaft's set speed), ``load_nm`` (M1 on the input shaft),
    ``phase_rad`` (the input shaft's start angle): per run (broadcast).  ``ecc [R, N, 4]`` (or
    ``[N, 4]``): each stage's runout, default the model's; ``gear_offset [R, N]`` (or ``[N]``):
    each stage's gear tooth at mesh 0.  Returns a :class:`TrainRun`: ``pinion_y [R, n]``
    (``n = n_steps - record_from``) and, on request, ``states``, ``angles`` (``(first, every,
    count)``: each shaft's ``u`` at steps ``first + i every``) and ``dofs`` (those states at every
    recorded step, e.g. every bearing's deflection and rate for the housing's forces).
    """
    for key, v, lo in (("substeps", substeps, 1), ("event_depth", event_depth, 0), ("lanes", lanes, 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"{key} = {v!r}: expected an integer >= {lo}")
    if lanes > _LW or event_depth > 30:
        raise ValueError(f"lanes = {lanes}, event_depth = {event_depth}: expected at most {_LW} and 30")
    for cm in tm.meshes:
        if cm.tables.z1 > 61:
            raise ValueError(f"pinion teeth = {cm.tables.z1}: the fast path takes at most 61")
    n = tm.n_stages
    phase = np.atleast_1d(np.asarray(phase_rad, dtype=float))
    n_runs = phase.size
    speed = np.broadcast_to(np.asarray(speed_rpm, dtype=float), (n_runs,)).copy()
    load = np.broadcast_to(np.asarray(load_nm, dtype=float), (n_runs,)).copy()
    if not np.all(np.isfinite(speed) & (speed > 0)):
        raise ValueError(f"speed_rpm = {speed_rpm!r}: expected finite values > 0")
    if not 0 <= record_from < n_steps:
        raise ValueError(f"record_from = {record_from}: expected 0 <= record_from < n_steps = {n_steps}")
    ecc = np.broadcast_to(tm.ecc if ecc is None else np.asarray(ecc, dtype=float), (n_runs, n, 4))
    goff = np.broadcast_to(np.zeros(n, np.int64) if gear_offset is None else np.asarray(gear_offset), (n_runs, n))
    if not np.issubdtype(goff.dtype, np.integer):
        raise ValueError(f"gear_offset = {gear_offset!r}: expected integers (gear teeth)")
    goff = np.mod(goff, [cm.z2 for cm in tm.meshes])
    if x0 is None:
        x0 = np.stack([tm.static_state(float(ph), float(ld), g, e)
                       for ph, ld, g, e in zip(phase, load, goff, ecc, strict=True)])
    x0 = np.ascontiguousarray(np.atleast_2d(np.asarray(x0, dtype=float)))
    if x0.shape != (n_runs, tm.n_state):
        raise ValueError(f"x0 of shape {x0.shape}: expected ({n_runs}, {tm.n_state})")
    a_first, a_every, a_count = (0, 1, 0) if angles is None else (int(v) for v in angles)
    if a_first < 0 or a_every < 1 or a_count < 0:
        raise ValueError(f"angles = {angles!r}: expected (first >= 0, every >= 1, count >= 0)")
    dof_idx = np.asarray(dofs, dtype=np.int64).reshape(-1)
    if dof_idx.size and (dof_idx.min() < 0 or dof_idx.max() >= tm.n_state):
        raise ValueError(f"dofs = {dofs!r}: expected state indices in 0..{tm.n_state - 1}")
    n_out = n_steps - record_from
    out_y1 = np.empty((n_runs, n_out))
    out_states = np.empty((n_runs, n_out if states else 0, tm.n_state))
    out_angles = np.full((n_runs, a_count, n + 1), np.nan)
    out_dofs = np.empty((n_runs, n_out if dof_idx.size else 0, max(dof_idx.size, 1)))
    omega = 2 * np.pi * speed / 60.0
    omk = np.ascontiguousarray(omega[:, None] * tm.speeds[None, :n])
    phk = np.ascontiguousarray(phase[:, None] * tm.speeds[None, :n] + tm.mesh_phase[None, :])
    tp, tg, rows, n_pieces = _tables(tm)
    has_ecc = np.any(ecc[:, :, [0, 2]] != 0.0, axis=(0, 2))
    p, mp = _params(tm, n_pieces, has_ecc)
    _integrate(x0, omk, phk, np.ascontiguousarray(ecc.reshape(n_runs, 4 * n)),
               np.ascontiguousarray(goff, dtype=float), load, rows, p, mp, np.ascontiguousarray(tm.minv),
               np.ascontiguousarray(tm.kr), np.ascontiguousarray(tm.cr), tp, tg, 1.0 / fs_hz, int(substeps),
               int(n_steps), int(record_from), out_y1, out_states, int(event_depth), int(lanes), a_first, a_every,
               out_angles, dof_idx if dof_idx.size else np.zeros(1, np.int64), out_dofs)
    return TrainRun(pinion_y=out_y1, states=out_states if states else None,
                    angles=out_angles if angles is not None else None, dofs=out_dofs if dof_idx.size else None)
