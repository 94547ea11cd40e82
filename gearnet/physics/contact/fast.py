"""Compiled, batched fast path of the one-way contact model (:mod:`gearnet.physics.contact.model`):
its entry point, tables and parameters here, the numba kernel in
:mod:`gearnet.physics.contact.kernel`.

The same equations as :meth:`ContactModel.rhs`, on the same C2 spline coefficients, integrated
with the fixed-step Dormand-Prince 5(4) pair (its fifth-order solution, first stage same as last:
6 right-hand sides per step), ``contact_substeps`` steps per internal sample, compiled with numba.

* **Lanes.**  A batch of runs of one class (same tables; each run its own speed, load, start
  angle and eccentricity) is integrated in groups of ``lanes`` runs side by side: each phase of
  the right-hand side (kinematics, candidate pairs, forces) is one loop over the lanes, whose
  iterations are independent, so the CPU overlaps the runs' dependency chains (one run at a time
  is 2.0x slower here).  Each lane does exactly the arithmetic a lone run does, so the result of
  a run does not depend on its lane, its group or the batch (bit-identical; tests/test_contact.py).
* **Vectorised lane loops.**  Every per-lane array is flat, row ``a`` of lane ``ln`` at
  ``a * 8 + ln`` (at most 8 lanes, one AVX-512 register of doubles), indexed by unsigned
  integers: numba then emits no negative-index wrap-around, every access is affine in the lane
  with compile-time distances, and LLVM vectorises the kinematics, the structural forces and the
  stage updates across the lanes.  The candidate pairs stay one scalar loop per lane (their table
  reads are data-dependent, so LLVM cannot bound them against the stores); within a lane the
  candidates accumulate in registers.  Without fast-math the vector and scalar code do the same
  IEEE operations in the same order, so the output is the same to the bit as the scalar kernel's
  (and as any lane count's).
* **Pairs that cannot touch.**  A candidate pair is skipped before its gap splines are evaluated
  when the mesh deflection is below the sum of lower bounds of the two gap pieces (the minimum of
  each cubic piece, from its ends and the roots of its derivative): exact, and most candidates
  (those in the extension zones) end there.
* **Contact changes.**  The right-hand side is smooth in the state except where a pair touches,
  separates or its force clamps at 0 (or the back flank touches).  A step across which a run's
  contact status changes is redone for that run alone by halving: each half whose end status
  differs from its start is halved again, down to ``event_depth`` halvings (1/256 of the step at
  the default 8), so the change is passed in a step of that size while the rest of the step keeps
  long sub-steps (about 2 x depth sub-steps per change instead of 2^depth).
* **Runout.**  ``e1 sin(theta1 + phi1) + e2 sin(theta2 + phi2)`` with
  ``theta = phase + Omega t + u``:
  the sine and cosine of the nominal part are carried per run by exact rotations (re-synchronised
  with ``math.sin``/``math.cos`` every 64 steps and at every contact-change sub-step), the small
  angle u (~1e-5 rad) by its Taylor series to u^7 (exact in double precision for |u| < 0.05).

At the defaults (1 step per 1/102 400 s sample, depth 8, 1024-point tables) the error is below
1e-3 relative RMS against ``solve_ivp`` LSODA at rtol 1e-10 for every class, with and without
runout (``make bench BENCH=dynamics``).

The state has 14 entries: the 12 mechanical ones and the drive's integrator and motor torque
(:mod:`gearnet.physics.dynamics.drive`; bit 61 of the contact status marks the torque limit, so a step
across which the drive saturates is halved like a contact change).

Outputs per run: ``y1`` at every internal sample (the generator's anti-aliased read-out takes
its triangle-weighted second difference), optionally ``u1, u2`` every few samples (the
tachometer and the realised speed), the 14 states and every pinion tooth's pair force at the
samples (instrumented runs, tests).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .kernel import _LW, _NS, _integrate
from .model import ContactModel


class ContactRun(NamedTuple):
    """What :func:`simulate_contact_batch` returns; the outputs not asked for are None."""

    pinion_y: np.ndarray
    """The pinion's vertical displacement [m], ``[R, n]``."""
    states: np.ndarray | None
    """The 14 states at every recorded step, ``[R, n, 14]`` (``states=True``)."""
    pair_forces: np.ndarray | None
    """Each pinion tooth's pair force [N], ``[R, n, z1]`` (``forces=True``)."""
    angles: np.ndarray | None
    """``u1, u2`` [rad] at the steps ``angles`` names, ``[R, count, 2]``."""
    dofs: np.ndarray | None
    """The states ``dofs`` names at every recorded step, ``[R, n, len(dofs)]``."""


__all__ = ["ContactRun", "simulate_contact_batch", "solver_is_compiled", "kernel_signatures", "piece_minima"]


def _params(cm: ContactModel) -> np.ndarray:
    """The kernel's parameter vector, in the order of the indices ``_RB1`` ... of
    :mod:`.contact_kernel` (which reads it): geometry, reciprocal masses and inertias (1/kg,
    1/(kg m^2)), structural stiffness/damping, table grid (rad), back flank."""
    p, tb = cm.model.params, cm.tables
    pitch = 2.0 * math.pi / tb.z1
    return np.array([cm.rb1, cm.rb2, cm.ratio, p.mesh_damping_s, 1.0 / p.mass_pinion_kg,
                     1.0 / p.mass_gear_kg, 1.0 / p.inertia_pinion_kg_m2, 1.0 / p.inertia_gear_kg_m2,
                     1.0 / p.inertia_motor_kg_m2, 1.0 / p.inertia_load_kg_m2,
                     p.bearing_stiffness_n_per_m, p.bearing_damping_n_s_per_m,
                     p.coupling_stiffness_n_m_per_rad, p.coupling_damping_n_m_s_per_rad,
                     tb.psi0, tb.psi_end, 1.0 / tb.dpsi, tb.dpsi, pitch, 1.0 / cm.ratio, tb.k_back,
                     tb.backlash_m, float(math.ceil((tb.psi_end - tb.psi0) / pitch)),
                     1.0 / pitch, *cm.drive.as_array(), float(tb.z1), float(cm.z2)])


def piece_minima(c: np.ndarray, h: float) -> np.ndarray:
    """Lower bound of each cubic spline piece over ``[0, h]``: the kernel's test to skip a pair.

    Parameters
    ----------
    c : numpy.ndarray
        Cubic pieces ``[..., 4]``, highest power first (a gap table's pieces are in m).
    h : float
        Length of every piece (the table's step, e.g. ``dpsi`` [rad]).

    Returns
    -------
    numpy.ndarray
        ``[...]``: the minimum of each piece at its ends and at the roots of its derivative,
        less 1e-15 (in the unit of ``c``).

    Examples
    --------
    >>> import numpy as np
    >>> float(piece_minima(np.array([1.0, 0.0, -1.0, 0.0]), 1.0))  # x^3 - x on [0, 1]
    -0.3849001794597515
    """
    x = [np.zeros(c.shape[:-1]), np.full(c.shape[:-1], h)]
    a, b, cc = 3.0 * c[..., 0], 2.0 * c[..., 1], c[..., 2]
    disc = np.sqrt(np.maximum(b * b - 4.0 * a * cc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        for root in ((-b + disc) / (2.0 * a), (-b - disc) / (2.0 * a), -cc / b):
            x.append(np.where(np.isfinite(root), np.clip(root, 0.0, h), 0.0))
    vals = [((c[..., 0] * xi + c[..., 1]) * xi + c[..., 2]) * xi + c[..., 3] for xi in x]
    return np.min(vals, axis=0) - 1e-15


def _kernel_tables(tb) -> tuple[np.ndarray, np.ndarray]:
    """The spline pieces as the kernel reads them: ``tp [rows, n-1, 9]`` = gp, k (pinion side,
    per tooth row) and a lower bound of gp over the piece, ``tg [gear rows, n-1, 5]`` = gg and
    its bound."""
    tp = np.concatenate([tb.gpc, tb.kc, piece_minima(tb.gpc, tb.dpsi)[..., None]], axis=2)
    tg = np.concatenate([tb.ggc, piece_minima(tb.ggc, tb.dpsi)[..., None]], axis=2)
    return np.ascontiguousarray(tp), np.ascontiguousarray(tg)


def kernel_signatures() -> list:
    """The argument types the solver kernel is compiled for in this process.

    Returns
    -------
    list
        numba's signatures of the integration kernel: empty until the first simulation (or
        ``gearnet warmup``) compiles it or loads it from numba's on-disk cache.
    """
    return list(_integrate.signatures)


def solver_is_compiled() -> bool:
    """Whether the solver kernel is compiled in this process or in numba's on-disk cache for this
    source (so the next simulation starts at once); best effort: True when it cannot be told."""
    try:
        return bool(_integrate.signatures) or bool(_integrate._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 - numba internals of another version: say nothing
        return True


def _kernel_rows(cm: ContactModel) -> np.ndarray:
    """The row of each pinion tooth, then of each gear tooth (int64, ``z1 + z2``)."""
    tb = cm.tables
    gear = tb.row_of_gear_tooth[np.arange(cm.z2) % tb.z2]
    return np.ascontiguousarray(np.concatenate([tb.row_of_tooth, gear]), dtype=np.int64)


def simulate_contact_batch(cm: ContactModel, *, speed_rpm, load_nm, phase_rad, fs_hz: float,
                           n_steps: int, record_from: int = 0, substeps: int = 1, ecc=None,
                           x0: np.ndarray | None = None, states: bool = False,
                           forces: bool = False, event_depth: int = 8, lanes: int = 8,
                           angles: tuple[int, int, int] | None = None,
                           dofs: tuple[int, ...] = (), gear_offset=0) -> ContactRun:
    """Simulate R runs of one class for ``n_steps`` samples at ``fs_hz`` (Dormand-Prince,
    ``substeps`` steps per sample); each run from its own static state unless ``x0 [R, 14]`` is
    given (``[R, 12]``: mechanical states, the drive starting in equilibrium at ``load_nm``).

    ``speed_rpm`` (the drive's set speed), ``load_nm`` (M1), ``phase_rad``: per run (broadcast);
    ``ecc [R, 4]`` = (e1 m, phi1, e2 m, phi2); ``gear_offset`` (per run, broadcast): the gear
    tooth that meets pinion tooth 0 at mesh 0 (:class:`ContactModel`).  Returns a
    :class:`ContactRun`: ``pinion_y [R, n]`` (m, ``n = n_steps - record_from``) and, on request
    (else None), ``states`` [R, n, 14], ``pair_forces`` [R, n, z1] (N, per pinion tooth) and,
    with ``angles = (first, every, count)``, ``angles`` [R, count, 2]: ``u1, u2`` (rad, from the
    nominal rotation) at steps ``first + i every`` (the tachometer and the realised speed); with
    ``dofs`` (state indices), ``dofs`` [R, n, len(dofs)]: those states at every recorded step
    (e.g. ``(0, 1, 6, 7)``, the bearing deflections and their rates, which give the forces on the
    housing).
    ``event_depth``: halvings of a step across which the contact status changes (0: none);
    ``lanes``: runs integrated side by side, 1 to 8 (the result does not depend on it).
    """
    for key, v, lo in (("substeps", substeps, 1), ("event_depth", event_depth, 0),
                       ("lanes", lanes, 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"{key} = {v!r}: expected an integer >= {lo}")
    if cm.tables.z1 > 61:
        raise ValueError(f"pinion teeth = {cm.tables.z1}: the fast path takes at most 61")
    if cm.tables.z2 not in (1, cm.z2):
        raise ValueError(f"gear rows for {cm.tables.z2} teeth: expected 1 or the gear's {cm.z2}")
    if lanes > _LW:
        raise ValueError(f"lanes = {lanes}: expected at most {_LW} runs side by side")
    if event_depth > 30:
        raise ValueError(f"event_depth = {event_depth}: expected at most 30 halvings")
    phase = np.atleast_1d(np.asarray(phase_rad, dtype=float))
    n_runs = phase.size
    speed = np.broadcast_to(np.asarray(speed_rpm, dtype=float), (n_runs,)).copy()
    load = np.broadcast_to(np.asarray(load_nm, dtype=float), (n_runs,)).copy()
    if not np.all(np.isfinite(speed) & (speed > 0)):
        raise ValueError(f"speed_rpm = {speed_rpm!r}: expected finite values > 0")
    if not 0 <= record_from < n_steps:
        raise ValueError(f"record_from = {record_from}: expected 0 <= record_from < n_steps = "
                         f"{n_steps}")
    ecc = np.zeros((n_runs, 4)) if ecc is None else np.broadcast_to(np.asarray(ecc, dtype=float),
                                                                     (n_runs, 4))
    goff = np.broadcast_to(np.asarray(gear_offset), (n_runs,))
    if not np.issubdtype(goff.dtype, np.integer):
        raise ValueError(f"gear_offset = {gear_offset!r}: expected integers (gear teeth)")
    goff = np.mod(goff, cm.z2)
    if x0 is None:
        x0 = np.stack([cm.static_state(float(ph), float(ld), int(g), tuple(e))
                       for ph, ld, g, e in zip(phase, load, goff, ecc, strict=True)])
    ecc = np.ascontiguousarray(np.concatenate([ecc, goff[:, None].astype(float)], axis=1))
    x0 = full_state(cm, x0, load)
    a_first, a_every, a_count = (0, 1, 0) if angles is None else (int(v) for v in angles)
    if a_first < 0 or a_every < 1 or a_count < 0:
        raise ValueError(f"angles = {angles!r}: expected (first >= 0, every >= 1, count >= 0)")
    n_out = n_steps - record_from
    tb = cm.tables
    out_y1 = np.empty((n_runs, n_out))
    out_states = np.empty((n_runs, n_out if states else 0, _NS))
    out_forces = np.empty((n_runs, n_out if forces else 0, tb.z1))
    out_angles = np.full((n_runs, a_count, 2), np.nan)
    dof_idx = np.asarray(dofs, dtype=np.int64).reshape(-1)
    if dof_idx.size and (dof_idx.min() < 0 or dof_idx.max() >= _NS):
        raise ValueError(f"dofs = {dofs!r}: expected state indices in 0..{_NS - 1}")
    out_dofs = np.empty((n_runs, n_out if dof_idx.size else 0, max(dof_idx.size, 1)))
    omega = 2 * np.pi * speed / 60.0
    tp, tg = _kernel_tables(tb)
    _integrate(x0, omega, load, phase, ecc, _kernel_rows(cm), _params(cm), tp, tg, 1.0 / fs_hz,
               int(substeps), int(n_steps), int(record_from),
               out_y1, out_states, out_forces, int(event_depth), int(lanes), a_first, a_every,
               out_angles, dof_idx if dof_idx.size else np.zeros(1, np.int64), out_dofs)
    return ContactRun(pinion_y=out_y1, states=out_states if states else None,
                      pair_forces=out_forces if forces else None,
                      angles=out_angles if angles is not None else None,
                      dofs=out_dofs if dof_idx.size else None)


def full_state(cm: ContactModel, x0, load_nm) -> np.ndarray:
    """``x0 [R, 14]`` as given, or ``[R, 12]`` with the drive in equilibrium at ``load_nm``."""
    from ..dynamics.drive import drive_initial_states

    x = np.atleast_2d(np.asarray(x0, dtype=float))
    if x.shape[-1] == 12:
        load = np.broadcast_to(np.asarray(load_nm, dtype=float), (x.shape[0],))
        x = np.concatenate([x, np.stack([drive_initial_states(cm.drive, ld) for ld in load])], axis=1)
    if x.shape[-1] != _NS:
        raise ValueError(f"x0 has {x.shape[-1]} states per run: expected 14 (or 12 mechanical)")
    return np.ascontiguousarray(x)
