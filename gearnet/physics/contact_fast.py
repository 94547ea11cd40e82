"""Compiled, batched fast path of the one-way contact model (:mod:`gearnet.physics.contact`).

Classic fixed-step RK4 (``contact_substeps`` steps per internal sample) of the same equations
as :meth:`ContactModel.rhs`, compiled with numba and run over a batch of runs that share a
class (tables) but each have their own speed, load, start angle and eccentricity.  The pair
tables are piecewise linear in the pair angle, so the right-hand side is continuous in the
state except where a pair touches or separates; the step is small against those events
(1/409 600 s at the defaults: 0.018 deg of pinion rotation), which keeps the error below 1e-3
relative RMS against ``solve_ivp`` Radau at rtol 1e-9 (``make bench BENCH=dynamics``).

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


@njit(cache=True, inline="always")
def _spl(coef, r, i, x):
    c0, c1, c2, c3 = coef[r, i, 0], coef[r, i, 1], coef[r, i, 2], coef[r, i, 3]
    return ((c0 * x + c1) * x + c2) * x + c3, (3.0 * c0 * x + 2.0 * c1) * x + c2


@njit(cache=True, fastmath=False)
def _rhs(t, x, out, fpair, omega, torque, phase, e1, p1, e2, p2, k_tab, gp_tab, gg_tab, rows,
         psi0, dpsi, n_tab, k_back, backlash, par, dk_tab, dgp_tab, dgg_tab):
    rb1, rb2, ratio, mu = par[0], par[1], par[2], par[3]
    m1, m2, i1, i2, im, ib = par[4], par[5], par[6], par[7], par[8], par[9]
    kr, cr, kc, cc = par[10], par[11], par[12], par[13]
    z1 = rows.shape[0]
    pitch = 2.0 * math.pi / z1
    psi_end = psi0 + dpsi * (n_tab - 1)
    y1, y2, u1, u2, um, ub = x[0], x[1], x[2], x[3], x[4], x[5]
    v1, v2, w1r, w2r, wm, wb = x[6], x[7], x[8], x[9], x[10], x[11]
    th1 = phase + omega * t + u1
    thg = phase + omega * t + u2 / ratio
    th2 = ratio * (phase + omega * t) + u2
    ecc = 0.0
    de1 = 0.0
    de2 = 0.0
    if e1 != 0.0:
        ecc += e1 * math.sin(th1 + p1)
        de1 = e1 * math.cos(th1 + p1)
    if e2 != 0.0:
        ecc += e2 * math.sin(th2 + p2)
        de2 = e2 * math.cos(th2 + p2)
    delta = rb1 * u1 - rb2 * u2 - y1 + y2
    ddelta = rb1 * w1r - rb2 * w2r - v1 + v2
    w1 = omega + w1r
    wg = omega + w2r / ratio
    ftot = 0.0
    tq1 = 0.0
    tq2 = 0.0
    sig = 0
    # candidate teeth: psi1_j = theta1 - j p in [psi0, psi_end)
    base = th1 - psi0
    jmax = math.floor(base / pitch)  # largest j with psi1_j >= psi0 (unwrapped)
    nj = int(math.ceil((psi_end - psi0) / pitch)) + 1
    for c in range(nj):
        jj = jmax - c
        psi1 = th1 - jj * pitch
        if psi1 >= psi_end:
            break
        tooth = jj % z1
        psig = psi1 + (thg - th1)
        if psig <= psi0 or psig >= psi_end:
            continue
        r = rows[tooth]
        u = (psi1 - psi0) / dpsi
        i = int(math.floor(u))
        if i > n_tab - 2:
            i = n_tab - 2
        if i < 0:
            i = 0
        f = (u - i) * dpsi
        gp, dgp = _spl(dgp_tab, r, i, f)
        ug = (psig - psi0) / dpsi
        ig = int(math.floor(ug))
        if ig > n_tab - 2:
            ig = n_tab - 2
        if ig < 0:
            ig = 0
        fg = (ug - ig) * dpsi
        gg, dgg = _spl(dgg_tab, 0, ig, fg)
        d = delta - gp - gg - ecc
        if d > 0.0:  # the stiffness only where the pair touches (gaps first: cheaper)
            k, dk = _spl(dk_tab, r, i, f)
            dd = ddelta - dgp * w1 - dgg * wg - de1 * w1 - de2 * (ratio * omega + w2r)
            fj = k * d + mu * k * dd
            if fj < 0.0:
                fj = 0.0
                sig += 1000 * (tooth + 1)
            else:
                sig += tooth + 1
            ftot += fj
            tq1 += fj * (rb1 - dgp - de1) + 0.5 * dk * d * d
            tq2 += fj * (-rb2 - dgg / ratio - de2)
            if fpair.shape[0] > 0:
                fpair[tooth] += fj
    fb = 0.0
    db = -(delta - ecc) - backlash
    if db > 0.0:
        fb = k_back * db - mu * k_back * ddelta
        sig += 1000000
        if fb < 0.0:
            fb = 0.0
            sig += 1000000
    out[0] = v1
    out[1] = v2
    out[2] = w1r
    out[3] = w2r
    out[4] = wm
    out[5] = wb
    out[6] = (ftot - fb - kr * y1 - cr * v1) / m1
    out[7] = (-(ftot - fb) - kr * y2 - cr * v2) / m2
    out[8] = (-tq1 + fb * rb1 - kc * (u1 - um) - cc * (w1r - wm)) / i1
    out[9] = (-tq2 - fb * rb2 - kc * (u2 - ub) - cc * (w2r - wb)) / i2
    out[10] = (torque - kc * (um - u1) - cc * (wm - w1r)) / im
    out[11] = (-torque / ratio - kc * (ub - u2) - cc * (wb - w2r)) / ib
    return sig


@njit(cache=True)
def _rk4(t, x, k1, hs, xt, k2, k3, k4, nofp, om, tq, ph, e1, p1, e2, p2, k_tab, gp_tab, gg_tab, rows,
         psi0, dpsi, n_tab, k_back, backlash, par, dk_tab, dgp_tab, dgg_tab):
    """One classic RK4 step of ``hs`` from ``x`` (``k1`` = rhs at ``(t, x)`` given), in place."""
    for a in range(12):
        xt[a] = x[a] + 0.5 * hs * k1[a]
    _rhs(t + 0.5 * hs, xt, k2, nofp, om, tq, ph, e1, p1, e2, p2, k_tab, gp_tab, gg_tab, rows,
         psi0, dpsi, n_tab, k_back, backlash, par, dk_tab, dgp_tab, dgg_tab)
    for a in range(12):
        xt[a] = x[a] + 0.5 * hs * k2[a]
    _rhs(t + 0.5 * hs, xt, k3, nofp, om, tq, ph, e1, p1, e2, p2, k_tab, gp_tab, gg_tab, rows,
         psi0, dpsi, n_tab, k_back, backlash, par, dk_tab, dgp_tab, dgg_tab)
    for a in range(12):
        xt[a] = x[a] + hs * k3[a]
    _rhs(t + hs, xt, k4, nofp, om, tq, ph, e1, p1, e2, p2, k_tab, gp_tab, gg_tab, rows,
         psi0, dpsi, n_tab, k_back, backlash, par, dk_tab, dgp_tab, dgg_tab)
    for a in range(12):
        x[a] += hs / 6.0 * (k1[a] + 2.0 * k2[a] + 2.0 * k3[a] + k4[a])


@njit(cache=True, fastmath=False)
def _integrate(x0, omega, torque, phase, ecc, k_tab, gp_tab, gg_tab, rows, psi0, dpsi, k_back,
               backlash, par, h, n_sub, n_steps, record_from, out_y1, out_states, out_forces,
               dk_tab, dgp_tab, dgg_tab, n_event):
    """RK4 of every run; a step across which the contact status changes (a pair touches,
    separates or its force clamps at 0, or the back flank touches) is redone as ``n_event``
    steps of ``hs / n_event`` (sub-stepping at contact changes)."""
    n_runs = x0.shape[0]
    n_tab = k_tab.shape[1]
    z1 = rows.shape[0]
    x = np.empty(12)
    xs = np.empty(12)
    xt = np.empty(12)
    k1 = np.empty(12)
    k1s = np.empty(12)
    k2 = np.empty(12)
    k3 = np.empty(12)
    k4 = np.empty(12)
    nofp = np.empty(0)
    fp = np.empty(z1)
    want_states = out_states.shape[1] > 0
    want_forces = out_forces.shape[1] > 0
    hs = h / n_sub
    hm = hs / n_event
    for r in range(n_runs):
        om, tq, ph = omega[r], torque[r], phase[r]
        e1, p1, e2, p2 = ecc[r, 0], ecc[r, 1], ecc[r, 2], ecc[r, 3]
        for a in range(12):
            x[a] = x0[r, a]
        sig0 = _rhs(0.0, x, k1, nofp, om, tq, ph, e1, p1, e2, p2, k_tab, gp_tab, gg_tab, rows,
                    psi0, dpsi, n_tab, k_back, backlash, par, dk_tab, dgp_tab, dgg_tab)
        for n in range(n_steps):
            t0 = n * h
            if n >= record_from:
                o = n - record_from
                out_y1[r, o] = x[0]
                if want_states:
                    for a in range(12):
                        out_states[r, o, a] = x[a]
                if want_forces:
                    for a in range(z1):
                        fp[a] = 0.0
                    _rhs(t0, x, k2, fp, om, tq, ph, e1, p1, e2, p2, k_tab, gp_tab, gg_tab, rows,
                         psi0, dpsi, n_tab, k_back, backlash, par, dk_tab, dgp_tab, dgg_tab)
                    for a in range(z1):
                        out_forces[r, o, a] = fp[a]
            for s in range(n_sub):
                t = t0 + s * hs
                for a in range(12):
                    xs[a] = x[a]
                    k1s[a] = k1[a]
                _rk4(t, x, k1, hs, xt, k2, k3, k4, nofp, om, tq, ph, e1, p1, e2, p2, k_tab, gp_tab,
                     gg_tab, rows, psi0, dpsi, n_tab, k_back, backlash, par, dk_tab, dgp_tab,
                     dgg_tab)
                sig1 = _rhs(t + hs, x, k1, nofp, om, tq, ph, e1, p1, e2, p2, k_tab, gp_tab,
                            gg_tab, rows, psi0, dpsi, n_tab, k_back, backlash, par, dk_tab,
                            dgp_tab, dgg_tab)
                if sig1 != sig0 and n_event > 1:
                    for a in range(12):
                        x[a] = xs[a]
                        k1[a] = k1s[a]
                    for m in range(n_event):
                        tm = t + m * hm
                        if m > 0:
                            _rhs(tm, x, k1, nofp, om, tq, ph, e1, p1, e2, p2, k_tab, gp_tab,
                                 gg_tab, rows, psi0, dpsi, n_tab, k_back, backlash, par, dk_tab,
                                 dgp_tab, dgg_tab)
                        _rk4(tm, x, k1, hm, xt, k2, k3, k4, nofp, om, tq, ph, e1, p1, e2, p2,
                             k_tab, gp_tab, gg_tab, rows, psi0, dpsi, n_tab, k_back, backlash,
                             par, dk_tab, dgp_tab, dgg_tab)
                    sig1 = _rhs(t + hs, x, k1, nofp, om, tq, ph, e1, p1, e2, p2, k_tab, gp_tab,
                                gg_tab, rows, psi0, dpsi, n_tab, k_back, backlash, par, dk_tab,
                                dgp_tab, dgg_tab)
                sig0 = sig1


def _params(cm: ContactModel) -> np.ndarray:
    p = cm.model.params
    return np.array([cm.rb1, cm.rb2, cm.ratio, p.mesh_damping_s, p.mass_pinion_kg, p.mass_gear_kg,
                     p.inertia_pinion_kg_m2, p.inertia_gear_kg_m2, p.inertia_motor_kg_m2,
                     p.inertia_load_kg_m2, p.bearing_stiffness_n_per_m, p.bearing_damping_n_s_per_m,
                     p.coupling_stiffness_n_m_per_rad, p.coupling_damping_n_m_s_per_rad])


def simulate_contact_batch(cm: ContactModel, *, speed_rpm, load_nm, phase_rad, fs_hz: float,
                           n_steps: int, record_from: int = 0, substeps: int = 2, ecc=None,
                           x0: np.ndarray | None = None, states: bool = False,
                           forces: bool = False, event_substeps: int = 16) -> dict[str, np.ndarray]:
    """Simulate R runs of one class for ``n_steps`` samples at ``fs_hz`` (RK4, ``substeps`` per
    sample); each run from its own static state unless ``x0 [R, 12]`` is given.

    ``speed_rpm``, ``load_nm``, ``phase_rad``: per run (broadcast); ``ecc [R, 4]`` = (e1 m,
    phi1, e2 m, phi2).  Returns ``{"pinion_y": [R, n]}`` (m, ``n = n_steps - record_from``) and
    on request ``"states"`` [R, n, 12] and ``"pair_forces"`` [R, n, z1] (N, per pinion tooth).
    """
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
    _integrate(x0, omega, load, phase, ecc, tb.k, tb.gp, tb.gg[None, :], tb.row_of_tooth.astype(np.int64),
               tb.psi0, tb.dpsi, tb.k_back, tb.backlash_m, _params(cm), 1.0 / fs_hz, int(substeps),
               int(n_steps), int(record_from), out_y1, out_states, out_forces, tb.kc, tb.gpc,
               tb.ggc, int(event_substeps))
    res = {"pinion_y": out_y1}
    if states:
        res["states"] = out_states
    if forces:
        res["pair_forces"] = out_forces
    return res
