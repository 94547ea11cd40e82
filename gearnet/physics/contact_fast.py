"""Compiled, batched fast path of the one-way contact model (:mod:`gearnet.physics.contact`).

Classic fixed-step RK4 (``contact_substeps`` steps per internal sample) of the same equations
as :meth:`ContactModel.rhs`, on the same C2 spline coefficients, compiled with numba and run
over a batch of runs that share a class (tables) but each have their own speed, load, start
angle and eccentricity.  The right-hand side is smooth in the state except where a pair touches,
separates or its force clamps at 0 (and where the back flank touches): a step across which that
contact status changes is redone in ``event_substeps`` steps.  The right-hand side is one inlined
function with the reciprocals (masses, inertias, table step, ratio) precomputed, the gap splines
of a pair first and its stiffness spline only where it touches.  At the defaults (2 RK4 steps per
1/102 400 s sample, 64 at a contact change, 1024-point tables) the error is below 1e-3 relative
RMS against ``solve_ivp`` LSODA at rtol 1e-10 for every class (``make bench BENCH=dynamics``).

Outputs per run: ``y1`` at every internal sample (the generator's anti-aliased read-out takes
its triangle-weighted second difference), optionally the 12 states and every pinion tooth's
pair force at the samples (instrumented runs, tests).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .contact import ContactModel

__all__ = ["simulate_contact_batch"]


# parameter vector P (float64): see _params
_RB1, _RB2, _RATIO, _MU, _IM1, _IM2, _II1, _II2, _IIM, _IIB, _KR, _CR, _KC, _CC = range(14)
_PSI0, _PSIEND, _IDPSI, _DPSI, _PITCH, _IRATIO, _KBACK, _BACKLASH, _NJ = range(14, 23)


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _rhs(t, x, lx, out, lo, fpair, omega, torque, phase, e1, p1, e2, p2, rows, P, tp, tg):
    """Right-hand side of :meth:`ContactModel.rhs` (same operations on the same spline
    coefficients) at the state ``x[lx]``, written to ``out[lo]``; returns the contact signature
    (which pairs touch, clamp, back flank)."""
    rb1, rb2, ratio, mu = P[_RB1], P[_RB2], P[_RATIO], P[_MU]
    psi0, psi_end, idpsi, dpsi = P[_PSI0], P[_PSIEND], P[_IDPSI], P[_DPSI]
    pitch = P[_PITCH]
    n_last = tg.shape[0] - 1  # last spline piece
    z1 = rows.shape[0]
    y1, y2, u1, u2, um, ub = x[lx, 0], x[lx, 1], x[lx, 2], x[lx, 3], x[lx, 4], x[lx, 5]
    v1, v2, w1r, w2r, wm, wb = x[lx, 6], x[lx, 7], x[lx, 8], x[lx, 9], x[lx, 10], x[lx, 11]
    ot = phase + omega * t
    th1 = ot + u1
    dth = u2 * P[_IRATIO] - u1  # theta_g - theta_1
    ecc = 0.0
    de1 = 0.0
    de2 = 0.0
    if e1 != 0.0:
        ecc += e1 * math.sin(th1 + p1)
        de1 = e1 * math.cos(th1 + p1)
    if e2 != 0.0:
        th2 = ratio * ot + u2
        ecc += e2 * math.sin(th2 + p2)
        de2 = e2 * math.cos(th2 + p2)
    delta = rb1 * u1 - rb2 * u2 - y1 + y2
    ddelta = rb1 * w1r - rb2 * w2r - v1 + v2
    w1 = omega + w1r
    wg = omega + w2r * P[_IRATIO]
    dd0 = ddelta - de1 * w1 - de2 * (ratio * omega + w2r)
    base = delta - ecc
    ftot = 0.0
    tq1 = 0.0
    tq2 = 0.0
    sig = 0
    # candidate teeth: psi1_j = theta1 - j p in [psi0, psi_end)
    jmax = int(math.floor((th1 - psi0) / pitch))  # largest j with psi1_j >= psi0 (unwrapped)
    for c in range(int(P[_NJ])):
        jj = jmax - c
        psi1 = th1 - jj * pitch
        if psi1 >= psi_end:
            break
        psig = psi1 + dth
        if psig <= psi0 or psig >= psi_end:
            continue
        tooth = jj % z1
        r = rows[tooth]
        u = (psi1 - psi0) * idpsi
        i = int(u)  # u >= 0 here
        if i > n_last:
            i = n_last
        f = (u - i) * dpsi
        gp = ((tp[r, i, 0] * f + tp[r, i, 1]) * f + tp[r, i, 2]) * f + tp[r, i, 3]
        ug = (psig - psi0) * idpsi
        ig = int(ug)
        if ig > n_last:
            ig = n_last
        fg = (ug - ig) * dpsi
        gg = ((tg[ig, 0] * fg + tg[ig, 1]) * fg + tg[ig, 2]) * fg + tg[ig, 3]
        d = base - gp - gg
        if d > 0.0:  # the stiffness only where the pair touches (gaps first: cheaper)
            dgp = (3.0 * tp[r, i, 0] * f + 2.0 * tp[r, i, 1]) * f + tp[r, i, 2]
            dgg = (3.0 * tg[ig, 0] * fg + 2.0 * tg[ig, 1]) * fg + tg[ig, 2]
            k = ((tp[r, i, 4] * f + tp[r, i, 5]) * f + tp[r, i, 6]) * f + tp[r, i, 7]
            dk = (3.0 * tp[r, i, 4] * f + 2.0 * tp[r, i, 5]) * f + tp[r, i, 6]
            dd = dd0 - dgp * w1 - dgg * wg
            fj = k * d + mu * k * dd
            if fj < 0.0:
                fj = 0.0
                sig += 1000 * (tooth + 1)
            else:
                sig += tooth + 1
            ftot += fj
            tq1 += fj * (rb1 - dgp - de1) + 0.5 * dk * d * d
            tq2 += fj * (-rb2 - dgg * P[_IRATIO] - de2)
            if fpair.shape[0] > 0:
                fpair[tooth] += fj
    fb = 0.0
    db = -base - P[_BACKLASH]
    if db > 0.0:
        kb = P[_KBACK]
        fb = kb * db - mu * kb * ddelta
        sig += 1000000
        if fb < 0.0:
            fb = 0.0
            sig += 1000000
    kr, cr, kc, cc = P[_KR], P[_CR], P[_KC], P[_CC]
    fm = ftot - fb
    out[lo, 0] = v1
    out[lo, 1] = v2
    out[lo, 2] = w1r
    out[lo, 3] = w2r
    out[lo, 4] = wm
    out[lo, 5] = wb
    out[lo, 6] = (fm - kr * y1 - cr * v1) * P[_IM1]
    out[lo, 7] = (-fm - kr * y2 - cr * v2) * P[_IM2]
    out[lo, 8] = (-tq1 + fb * rb1 - kc * (u1 - um) - cc * (w1r - wm)) * P[_II1]
    out[lo, 9] = (-tq2 - fb * rb2 - kc * (u2 - ub) - cc * (w2r - wb)) * P[_II2]
    out[lo, 10] = (torque - kc * (um - u1) - cc * (wm - w1r)) * P[_IIM]
    out[lo, 11] = (-torque * P[_IRATIO] - kc * (ub - u2) - cc * (wb - w2r)) * P[_IIB]
    return sig


@njit(cache=True, fastmath=False, error_model="numpy")
def _integrate(x0, omega, torque, phase, ecc, rows, P, tp, tg, h, n_sub, n_steps, record_from,
               out_y1, out_states, out_forces, n_event, n_lanes):
    """RK4 of every run, ``n_lanes`` runs side by side (independent dependency chains for the
    CPU to overlap; each run's arithmetic is the same whatever its lane or batch.  Measured
    neutral on the 2-core development machine: 93 ms per simulated second with 1 or 4 lanes).  A step across
    which a run's contact status changes (a pair touches, separates or its force clamps at 0,
    or the back flank touches) is redone for that run as ``n_event`` steps of ``hs / n_event``
    (sub-stepping at contact changes)."""
    n_runs = x0.shape[0]
    z1 = rows.shape[0]
    L = n_lanes
    x = np.empty((L, 12))
    xs = np.empty((L, 12))
    xt = np.empty((L, 12))
    k1 = np.empty((L, 12))
    k1s = np.empty((L, 12))
    k2 = np.empty((L, 12))
    k3 = np.empty((L, 12))
    k4 = np.empty((L, 12))
    sig0 = np.empty(L, dtype=np.int64)
    nofp = np.empty(0)
    fp = np.empty(z1)
    want_states = out_states.shape[1] > 0
    want_forces = out_forces.shape[1] > 0
    hs = h / n_sub
    hh = 0.5 * hs
    h6 = hs / 6.0
    hm = hs / n_event
    hmh = 0.5 * hm
    hm6 = hm / 6.0
    for r0 in range(0, n_runs, L):
        nl = min(L, n_runs - r0)
        for ln in range(nl):
            r = r0 + ln
            for a in range(12):
                x[ln, a] = x0[r, a]
            sig0[ln] = _rhs(0.0, x, ln, k1, ln, nofp, omega[r], torque[r], phase[r], ecc[r, 0],
                           ecc[r, 1], ecc[r, 2], ecc[r, 3], rows, P, tp, tg)
        for n in range(n_steps):
            t0 = n * h
            if n >= record_from:
                o = n - record_from
                for ln in range(nl):
                    r = r0 + ln
                    out_y1[r, o] = x[ln, 0]
                    if want_states:
                        for a in range(12):
                            out_states[r, o, a] = x[ln, a]
                    if want_forces:
                        for a in range(z1):
                            fp[a] = 0.0
                        _rhs(t0, x, ln, k2, ln, fp, omega[r], torque[r], phase[r], ecc[r, 0],
                             ecc[r, 1], ecc[r, 2], ecc[r, 3], rows, P, tp, tg)
                        for a in range(z1):
                            out_forces[r, o, a] = fp[a]
            for s in range(n_sub):
                t = t0 + s * hs
                # classic RK4 stages, lane by lane (k1 = rhs at (t, x) is known)
                for ln in range(nl):
                    for a in range(12):
                        xs[ln, a] = x[ln, a]
                        k1s[ln, a] = k1[ln, a]
                        xt[ln, a] = x[ln, a] + hh * k1[ln, a]
                for ln in range(nl):
                    r = r0 + ln
                    _rhs(t + hh, xt, ln, k2, ln, nofp, omega[r], torque[r], phase[r], ecc[r, 0],
                         ecc[r, 1], ecc[r, 2], ecc[r, 3], rows, P, tp, tg)
                for ln in range(nl):
                    for a in range(12):
                        xt[ln, a] = x[ln, a] + hh * k2[ln, a]
                for ln in range(nl):
                    r = r0 + ln
                    _rhs(t + hh, xt, ln, k3, ln, nofp, omega[r], torque[r], phase[r], ecc[r, 0],
                         ecc[r, 1], ecc[r, 2], ecc[r, 3], rows, P, tp, tg)
                for ln in range(nl):
                    for a in range(12):
                        xt[ln, a] = x[ln, a] + hs * k3[ln, a]
                for ln in range(nl):
                    r = r0 + ln
                    _rhs(t + hs, xt, ln, k4, ln, nofp, omega[r], torque[r], phase[r], ecc[r, 0],
                         ecc[r, 1], ecc[r, 2], ecc[r, 3], rows, P, tp, tg)
                for ln in range(nl):
                    for a in range(12):
                        x[ln, a] += h6 * (k1[ln, a] + 2.0 * k2[ln, a] + 2.0 * k3[ln, a] + k4[ln, a])
                for ln in range(nl):
                    r = r0 + ln
                    om, tq, ph = omega[r], torque[r], phase[r]
                    e1, p1, e2, p2 = ecc[r, 0], ecc[r, 1], ecc[r, 2], ecc[r, 3]
                    sig1 = _rhs(t + hs, x, ln, k1, ln, nofp, om, tq, ph, e1, p1, e2, p2, rows, P,
                                tp, tg)
                    if sig1 != sig0[ln] and n_event > 1:
                        # the contact status changed inside the step: redo it in n_event steps
                        for a in range(12):
                            x[ln, a] = xs[ln, a]
                            k1[ln, a] = k1s[ln, a]
                        for m in range(n_event):
                            tm = t + m * hm
                            if m > 0:
                                _rhs(tm, x, ln, k1, ln, nofp, om, tq, ph, e1, p1, e2, p2, rows, P,
                                     tp, tg)
                            for a in range(12):
                                xt[ln, a] = x[ln, a] + hmh * k1[ln, a]
                            _rhs(tm + hmh, xt, ln, k2, ln, nofp, om, tq, ph, e1, p1, e2, p2, rows,
                                 P, tp, tg)
                            for a in range(12):
                                xt[ln, a] = x[ln, a] + hmh * k2[ln, a]
                            _rhs(tm + hmh, xt, ln, k3, ln, nofp, om, tq, ph, e1, p1, e2, p2, rows,
                                 P, tp, tg)
                            for a in range(12):
                                xt[ln, a] = x[ln, a] + hm * k3[ln, a]
                            _rhs(tm + hm, xt, ln, k4, ln, nofp, om, tq, ph, e1, p1, e2, p2, rows,
                                 P, tp, tg)
                            for a in range(12):
                                x[ln, a] += hm6 * (k1[ln, a] + 2.0 * k2[ln, a] + 2.0 * k3[ln, a]
                                                  + k4[ln, a])
                        sig1 = _rhs(t + hs, x, ln, k1, ln, nofp, om, tq, ph, e1, p1, e2, p2, rows,
                                    P, tp, tg)
                    sig0[ln] = sig1


def _params(cm: ContactModel) -> np.ndarray:
    """The kernel's parameter vector (indices ``_RB1`` ...): geometry, reciprocal masses and
    inertias (1/kg, 1/(kg m^2)), structural stiffness/damping, table grid (rad), back flank."""
    p, tb = cm.model.params, cm.tables
    pitch = 2.0 * math.pi / tb.z1
    return np.array([cm.rb1, cm.rb2, cm.ratio, p.mesh_damping_s, 1.0 / p.mass_pinion_kg,
                     1.0 / p.mass_gear_kg, 1.0 / p.inertia_pinion_kg_m2, 1.0 / p.inertia_gear_kg_m2,
                     1.0 / p.inertia_motor_kg_m2, 1.0 / p.inertia_load_kg_m2,
                     p.bearing_stiffness_n_per_m, p.bearing_damping_n_s_per_m,
                     p.coupling_stiffness_n_m_per_rad, p.coupling_damping_n_m_s_per_rad,
                     tb.psi0, tb.psi_end, 1.0 / tb.dpsi, tb.dpsi, pitch, 1.0 / cm.ratio, tb.k_back,
                     tb.backlash_m, float(math.ceil((tb.psi_end - tb.psi0) / pitch) + 1)])


def simulate_contact_batch(cm: ContactModel, *, speed_rpm, load_nm, phase_rad, fs_hz: float,
                           n_steps: int, record_from: int = 0, substeps: int = 2, ecc=None,
                           x0: np.ndarray | None = None, states: bool = False,
                           forces: bool = False, event_substeps: int = 64,
                           lanes: int = 4) -> dict[str, np.ndarray]:
    """Simulate R runs of one class for ``n_steps`` samples at ``fs_hz`` (RK4, ``substeps`` per
    sample); each run from its own static state unless ``x0 [R, 12]`` is given.

    ``speed_rpm``, ``load_nm``, ``phase_rad``: per run (broadcast); ``ecc [R, 4]`` = (e1 m,
    phi1, e2 m, phi2).  Returns ``{"pinion_y": [R, n]}`` (m, ``n = n_steps - record_from``) and
    on request ``"states"`` [R, n, 12] and ``"pair_forces"`` [R, n, z1] (N, per pinion tooth).
    ``event_substeps``: RK4 steps that replace a step across which the contact status changes;
    ``lanes``: runs integrated side by side (the result does not depend on it).
    """
    for key, v in (("substeps", substeps), ("event_substeps", event_substeps), ("lanes", lanes)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"{key} = {v!r}: expected an integer >= 1")
    phase = np.atleast_1d(np.asarray(phase_rad, dtype=float))
    n_runs = phase.size
    speed = np.broadcast_to(np.asarray(speed_rpm, dtype=float), (n_runs,)).copy()
    load = np.broadcast_to(np.asarray(load_nm, dtype=float), (n_runs,)).copy()
    if not np.all(np.isfinite(speed) & (speed > 0)):
        raise ValueError(f"speed_rpm = {speed_rpm!r}: expected finite values > 0")
    if not 0 <= record_from < n_steps:
        raise ValueError(f"record_from = {record_from}: expected 0 <= record_from < n_steps = {n_steps}")
    ecc = np.zeros((n_runs, 4)) if ecc is None else np.ascontiguousarray(
        np.broadcast_to(np.asarray(ecc, dtype=float), (n_runs, 4)))
    if x0 is None:
        x0 = np.stack([cm.static_state(float(ph), float(ld)) for ph, ld in zip(phase, load, strict=True)])
    x0 = np.ascontiguousarray(np.asarray(x0, dtype=float).reshape(n_runs, 12))
    n_out = n_steps - record_from
    tb = cm.tables
    out_y1 = np.empty((n_runs, n_out))
    out_states = np.empty((n_runs, n_out if states else 0, 12))
    out_forces = np.empty((n_runs, n_out if forces else 0, tb.z1))
    omega = 2 * np.pi * speed / 60.0
    tp = np.ascontiguousarray(np.concatenate([tb.gpc, tb.kc], axis=2))  # [rows, n-1, 8]: gp, k
    tg = np.ascontiguousarray(tb.ggc[0])
    _integrate(x0, omega, load, phase, ecc, np.ascontiguousarray(tb.row_of_tooth, dtype=np.int64),
               _params(cm), tp, tg, 1.0 / fs_hz, int(substeps), int(n_steps), int(record_from),
               out_y1, out_states, out_forces, int(event_substeps), int(lanes))
    res = {"pinion_y": out_y1}
    if states:
        res["states"] = out_states
    if forces:
        res["pair_forces"] = out_forces
    return res
