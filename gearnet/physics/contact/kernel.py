"""The compiled kernel of the contact fast path (:mod:`gearnet.physics.contact.fast`, which
prepares its tables and parameters and documents the method): the right-hand side of
:meth:`gearnet.physics.contact.model.ContactModel.rhs` over a group of runs side by side, the fixed-step
Dormand-Prince 5(4) step, and the integration loop with the halving at contact changes.

Everything here is numba ``@njit(cache=True)``; the right-hand side and the step are inlined into
:func:`_integrate` (see docs/physics.md, "Compilation", for why they are not called functions).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, uint64

__all__ = []

# parameter vector P (float64): see _params
_RB1, _RB2, _RATIO, _MU, _IM1, _IM2, _II1, _II2, _IIM, _IIB, _KR, _CR, _KC, _CC = range(14)
_PSI0, _PSIEND, _IDPSI, _DPSI, _PITCH, _IRATIO, _KBACK, _BACKLASH, _NJ, _IPITCH = range(14, 24)
_DKP, _DKI, _DITAU, _DLIM, _DINT = range(24, 29)  # the drive (gearnet.physics.dynamics.drive)
_Z1, _Z2 = 29, 30  # pinion and gear teeth (``rows`` holds z1 pinion rows, then z2 gear rows)
_NS = 14  # states: 12 mechanical, the drive's integrator and motor torque

# Dormand & Prince (1980) 5(4): nodes, stages, fifth-order weights (b2 = 0, b7 = 0: FSAL)
_C2, _C3, _C4, _C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0,
                                -5103.0 / 18656.0)
_B1, _B3, _B4, _B5, _B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
_NODES = np.array([0.0, _C2, _C3, _C4, _C5, 1.0])  # the 6 distinct stage times (stage 7 = t + H)

# per-lane work rows of W (float) in the right-hand side
(_W_TH1, _W_DTH, _W_BASE, _W_DD0, _W_W1, _W_WG, _W_DE1, _W_DE2, _W_JM, _W_T0, _W_FT, _W_TQ1,
 _W_TQ2, _W_G0) = range(14)
_N_W = 14
_RESYNC = 64  # steps between exact re-synchronisations of the runout rotations
#: lanes per group at most: every per-lane array is flat, row ``a`` of lane ``ln`` at
#: ``a * _LW + ln``, a compile-time stride, so the lane loops have affine, provably disjoint
#: accesses and LLVM vectorises them (unsigned lane indices, see :func:`_ix`)
_LW = 8
#: per-candidate work rows of CW, candidate c's row k at ``(c * _N_CW + k) * _LW``: whether the
#: pair lies inside the tables (1.0 / 0.0), the pinion and gear spline pieces and offsets
_CW_OK, _CW_I, _CW_F, _CW_IG, _CW_FG = range(5)
_N_CW = 5


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _ix(a, ln):
    """Flat index of row ``a`` (a compile-time constant where it is called) of lane ``ln``
    (uint64): unsigned, so numba emits no negative-index wrap-around and the address stays
    affine in the lane (what lets LLVM vectorise the lane loops)."""
    return uint64(a * _LW) + ln


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _cx(k, c, ln):
    """Flat index of row ``k`` of candidate ``c`` of lane ``ln`` (uint64) in ``CW``."""
    return uint64((c * _N_CW + k) * _LW) + ln


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _rhs(t, X, OUT, SIG, FC, TC, rec, lo, hi, omega, load_nm, phase, ecc, SC, W, CW, rows, P, tp, tg):
    """Right-hand side of :meth:`ContactModel.rhs` for lanes ``lo..hi-1`` at time ``t``.

    Every per-lane array is flat with rows ``_LW`` apart (:func:`_ix`).  ``X``, ``OUT`` [14]:
    states in, derivatives out.  ``SC`` [4]: sine and cosine of ``phase + omega t + phi1`` and of
    ``ratio (phase + omega t) + phi2``.  ``ecc`` [5]: the runout and (row 4) the gear tooth at
    mesh 0.  ``rows``: the table row of each pinion tooth, then of each gear tooth;
    ``tg`` [gear rows, n-1, 5].  ``SIG`` [L] (int): the contact status, one bit per pinion tooth
    whose pair carries force (bit 62: back flank, bit 61: the drive at its torque limit).
    ``load_nm`` is M1 [N m]: the brake holds M1 / ratio.  ``FC``, ``TC`` [NJ]: each candidate pair's
    force (N) and pinion tooth (written when ``rec``).  ``W`` [_N_W]: work space.
    """
    rb1, rb2, ratio, mu = P[_RB1], P[_RB2], P[_RATIO], P[_MU]
    psi0, psi_end, idpsi, dpsi = P[_PSI0], P[_PSIEND], P[_IDPSI], P[_DPSI]
    pitch, iratio, ipitch = P[_PITCH], P[_IRATIO], P[_IPITCH]
    n_last = tg.shape[1] - 1  # last spline piece
    z1, z2 = int(P[_Z1]), int(P[_Z2])
    fz1, fz2 = P[_Z1], P[_Z2]
    nj = int(P[_NJ])
    nl = hi - lo
    for i_ in range(nl):  # kinematics of the mesh
        ln = uint64(lo + i_)
        u1, u2 = X[_ix(2, ln)], X[_ix(3, ln)]
        om = omega[ln]
        ot = phase[ln] + om * t
        th1 = ot + u1
        # sin/cos of (nominal + u) from those of the nominal angle and the series of the small u
        q1 = u1 * u1
        su1 = u1 * (1.0 - q1 * (1.0 / 6.0 - q1 * (1.0 / 120.0 - q1 * (1.0 / 5040.0))))
        cu1 = 1.0 - q1 * (0.5 - q1 * (1.0 / 24.0 - q1 * (1.0 / 720.0)))
        q2 = u2 * u2
        su2 = u2 * (1.0 - q2 * (1.0 / 6.0 - q2 * (1.0 / 120.0 - q2 * (1.0 / 5040.0))))
        cu2 = 1.0 - q2 * (0.5 - q2 * (1.0 / 24.0 - q2 * (1.0 / 720.0)))
        e1, e2 = ecc[_ix(0, ln)], ecc[_ix(2, ln)]
        s1, c1, s2, c2 = SC[_ix(0, ln)], SC[_ix(1, ln)], SC[_ix(2, ln)], SC[_ix(3, ln)]
        ecc_d = e1 * (s1 * cu1 + c1 * su1) + e2 * (s2 * cu2 + c2 * su2)
        de1 = e1 * (c1 * cu1 - s1 * su1)
        de2 = e2 * (c2 * cu2 - s2 * su2)
        w1r, w2r = X[_ix(8, ln)], X[_ix(9, ln)]
        delta = rb1 * u1 - rb2 * u2 - X[_ix(0, ln)] + X[_ix(1, ln)]
        ddelta = rb1 * w1r - rb2 * w2r - X[_ix(6, ln)] + X[_ix(7, ln)]
        w1 = om + w1r
        W[_ix(_W_TH1, ln)] = th1
        W[_ix(_W_DTH, ln)] = u2 * iratio - u1  # theta_g - theta_1
        W[_ix(_W_BASE, ln)] = delta - ecc_d
        W[_ix(_W_DD0, ln)] = ddelta - de1 * w1 - de2 * (ratio * om + w2r)
        W[_ix(_W_W1, ln)] = w1
        W[_ix(_W_WG, ln)] = om + w2r * iratio
        W[_ix(_W_DE1, ln)] = de1
        W[_ix(_W_DE2, ln)] = de2
        jm = np.floor((th1 - psi0) * ipitch)  # largest j with psi1_j >= psi0 (unwrapped)
        W[_ix(_W_JM, ln)] = jm
        W[_ix(_W_T0, ln)] = jm - fz1 * np.floor(jm / fz1)  # its tooth (exact: jm is an integer < 2^53)
        jg = jm + ecc[_ix(4, ln)]
        W[_ix(_W_G0, ln)] = jg - fz2 * np.floor(jg / fz2)  # the gear tooth it meets
    n_last_f = float(n_last)
    for c in range(nj):  # each candidate pair j = jm - c: where it lies in the tables, all lanes
        for i_ in range(nl):
            ln = uint64(lo + i_)
            psi1 = W[_ix(_W_TH1, ln)] - (W[_ix(_W_JM, ln)] - c) * pitch
            psig = psi1 + W[_ix(_W_DTH, ln)]
            inside = (psi1 < psi_end) & (psig > psi0) & (psig < psi_end)
            CW[_cx(_CW_OK, c, ln)] = 1.0 if inside else 0.0
            u = (psi1 - psi0) * idpsi
            iu = min(np.trunc(u), n_last_f)  # = min(int(u), n_last): u >= 0 where inside
            CW[_cx(_CW_I, c, ln)] = iu
            CW[_cx(_CW_F, c, ln)] = (u - iu) * dpsi
            ug = (psig - psi0) * idpsi
            igu = min(np.trunc(ug), n_last_f)
            CW[_cx(_CW_IG, c, ln)] = igu
            CW[_cx(_CW_FG, c, ln)] = (ug - igu) * dpsi
    for i_ in range(nl):  # candidate pairs j = jm - c of each lane
        ln = uint64(lo + i_)
        base, dd0 = W[_ix(_W_BASE, ln)], W[_ix(_W_DD0, ln)]
        w1, wg = W[_ix(_W_W1, ln)], W[_ix(_W_WG, ln)]
        de1, de2 = W[_ix(_W_DE1, ln)], W[_ix(_W_DE2, ln)]
        t0, g0 = int(W[_ix(_W_T0, ln)]), int(W[_ix(_W_G0, ln)])
        ft, tq1, tq2 = 0.0, 0.0, 0.0
        sig = 0
        for c in range(nj):
            tooth = t0 - c
            if tooth < 0:
                tooth += z1
            gtooth = g0 - c
            if gtooth < 0:
                gtooth += z2
            if rec:
                FC[_ix(c, ln)] = 0.0
                TC[_ix(c, ln)] = tooth
            if CW[_cx(_CW_OK, c, ln)] == 0.0:
                continue
            r = uint64(rows[uint64(tooth)])
            rg = uint64(rows[uint64(z1 + gtooth)])
            i = uint64(CW[_cx(_CW_I, c, ln)])
            f = CW[_cx(_CW_F, c, ln)]
            ig = uint64(CW[_cx(_CW_IG, c, ln)])
            fg = CW[_cx(_CW_FG, c, ln)]
            if base <= tp[r, i, 8] + tg[rg, ig, 4]:
                continue  # below the pieces' lower bounds: cannot touch (exact)
            gp = ((tp[r, i, 0] * f + tp[r, i, 1]) * f + tp[r, i, 2]) * f + tp[r, i, 3]
            gg = ((tg[rg, ig, 0] * fg + tg[rg, ig, 1]) * fg + tg[rg, ig, 2]) * fg + tg[rg, ig, 3]
            d = base - gp - gg
            if d > 0.0:  # the stiffness only where the pair touches (gaps first: cheaper)
                dgp = (3.0 * tp[r, i, 0] * f + 2.0 * tp[r, i, 1]) * f + tp[r, i, 2]
                dgg = (3.0 * tg[rg, ig, 0] * fg + 2.0 * tg[rg, ig, 1]) * fg + tg[rg, ig, 2]
                k = ((tp[r, i, 4] * f + tp[r, i, 5]) * f + tp[r, i, 6]) * f + tp[r, i, 7]
                dk = (3.0 * tp[r, i, 4] * f + 2.0 * tp[r, i, 5]) * f + tp[r, i, 6]
                dd = dd0 - dgp * w1 - dgg * wg
                fj = k * d + mu * k * dd
                if fj > 0.0:
                    sig |= 1 << tooth
                else:
                    fj = 0.0
                ft += fj
                tq1 += fj * (rb1 - dgp - de1) + 0.5 * dk * d * d
                tq2 += fj * (-rb2 - dgg * iratio - de2)
                if rec:
                    FC[_ix(c, ln)] = fj
        W[_ix(_W_FT, ln)] = ft
        W[_ix(_W_TQ1, ln)] = tq1
        W[_ix(_W_TQ2, ln)] = tq2
        SIG[ln] = sig
    kb, backlash = P[_KBACK], P[_BACKLASH]
    kr, cr, kc, cc = P[_KR], P[_CR], P[_KC], P[_CC]
    dkp, dki, ditau, dlim, dint = P[_DKP], P[_DKI], P[_DITAU], P[_DLIM], P[_DINT]
    im1, im2, ii1, ii2, iim, iib = P[_IM1], P[_IM2], P[_II1], P[_II2], P[_IIM], P[_IIB]
    for i_ in range(nl):  # back flank, structure, output
        ln = uint64(lo + i_)
        y1, y2, u1, u2 = X[_ix(0, ln)], X[_ix(1, ln)], X[_ix(2, ln)], X[_ix(3, ln)]
        um, ub = X[_ix(4, ln)], X[_ix(5, ln)]
        v1, v2, w1r, w2r = X[_ix(6, ln)], X[_ix(7, ln)], X[_ix(8, ln)], X[_ix(9, ln)]
        wm, wb = X[_ix(10, ln)], X[_ix(11, ln)]
        ddelta = rb1 * w1r - rb2 * w2r - v1 + v2
        db = -W[_ix(_W_BASE, ln)] - backlash
        fbr = kb * db - mu * kb * ddelta
        fb = fbr if (db > 0.0) & (fbr >= 0.0) else 0.0
        sig = SIG[ln]
        if fb > 0.0:
            sig |= 1 << 62
        fm = W[_ix(_W_FT, ln)] - fb
        OUT[_ix(0, ln)] = v1
        OUT[_ix(1, ln)] = v2
        OUT[_ix(2, ln)] = w1r
        OUT[_ix(3, ln)] = w2r
        OUT[_ix(4, ln)] = wm
        OUT[_ix(5, ln)] = wb
        OUT[_ix(6, ln)] = (fm - kr * y1 - cr * v1) * im1
        OUT[_ix(7, ln)] = (-fm - kr * y2 - cr * v2) * im2
        OUT[_ix(8, ln)] = (-W[_ix(_W_TQ1, ln)] + fb * rb1 - kc * (u1 - um) - cc * (w1r - wm)) * ii1
        OUT[_ix(9, ln)] = (-W[_ix(_W_TQ2, ln)] - fb * rb2 - kc * (u2 - ub) - cc * (w2r - wb)) * ii2
        OUT[_ix(10, ln)] = (X[_ix(13, ln)] - kc * (um - u1) - cc * (wm - w1r)) * iim
        OUT[_ix(11, ln)] = (-load_nm[ln] * iratio - kc * (ub - u2) - cc * (wb - w2r)) * iib
        # the drive: PI on the speed error -wm, torque limit with conditional integration,
        # first-order torque loop (gearnet.physics.dynamics.drive.drive_derivatives)
        err = -wm
        cmd = dkp * err + dki * X[_ix(12, ln)]
        dz = dint * err
        if cmd > dlim or cmd < -dlim:
            cmd = dlim if cmd > 0.0 else -dlim
            sig |= 1 << 61
            if err * cmd > 0.0:
                dz = 0.0
        SIG[ln] = sig
        OUT[_ix(12, ln)] = dz
        OUT[_ix(13, ln)] = (cmd - X[_ix(13, ln)]) * ditau


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _stage(XT, X, H, K, s, b0, b1, b2, b3, b4, lo, hi):
    """``XT = X + H (b0 K[0] + ... + b{s-1} K[s-1])`` over lanes ``lo..hi-1`` (terms in order,
    the first ``s`` weights used; ``K`` [7, 14 * _LW])."""
    nl = hi - lo
    for a in range(_NS):
        for i_ in range(nl):
            j = _ix(a, uint64(lo + i_))
            acc = b0 * K[0, j]
            if s > 1:
                acc = acc + b1 * K[1, j]
            if s > 2:
                acc = acc + b2 * K[2, j]
            if s > 3:
                acc = acc + b3 * K[3, j]
            if s > 4:
                acc = acc + b4 * K[4, j]
            XT[j] = X[j] + H * acc


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _dp5_step(t, H, X, K, XT, XO, SIG, FC, TC, lo, hi, omega, load_nm, phase, ecc, SCS, W, CW, rows, P,
              tp, tg):
    """One Dormand-Prince step of lanes ``lo..hi-1`` from ``(t, X)`` with ``K[0] = f(t, X)``:
    ``XO`` the fifth-order solution at ``t + H``, ``K[6] = f(t + H, XO)``, ``SIG`` its signature.
    ``SCS`` [6, 4 * _LW]: the runout sines/cosines at the 6 stage times."""
    _stage(XT, X, H, K, 1, _A21, 0.0, 0.0, 0.0, 0.0, lo, hi)
    _rhs(t + _C2 * H, XT, K[1], SIG, FC, TC, False, lo, hi, omega, load_nm, phase, ecc,
         SCS[1], W, CW, rows, P, tp, tg)
    _stage(XT, X, H, K, 2, _A31, _A32, 0.0, 0.0, 0.0, lo, hi)
    _rhs(t + _C3 * H, XT, K[2], SIG, FC, TC, False, lo, hi, omega, load_nm, phase, ecc,
         SCS[2], W, CW, rows, P, tp, tg)
    _stage(XT, X, H, K, 3, _A41, _A42, _A43, 0.0, 0.0, lo, hi)
    _rhs(t + _C4 * H, XT, K[3], SIG, FC, TC, False, lo, hi, omega, load_nm, phase, ecc,
         SCS[3], W, CW, rows, P, tp, tg)
    _stage(XT, X, H, K, 4, _A51, _A52, _A53, _A54, 0.0, lo, hi)
    _rhs(t + _C5 * H, XT, K[4], SIG, FC, TC, False, lo, hi, omega, load_nm, phase, ecc,
         SCS[4], W, CW, rows, P, tp, tg)
    _stage(XT, X, H, K, 5, _A61, _A62, _A63, _A64, _A65, lo, hi)
    _rhs(t + H, XT, K[5], SIG, FC, TC, False, lo, hi, omega, load_nm, phase, ecc,
         SCS[5], W, CW, rows, P, tp, tg)
    nl = hi - lo
    for a in range(_NS):
        for i_ in range(nl):
            j = _ix(a, uint64(lo + i_))
            XO[j] = X[j] + H * (_B1 * K[0, j] + _B3 * K[2, j] + _B4 * K[3, j] + _B5 * K[4, j]
                                + _B6 * K[5, j])
    _rhs(t + H, XO, K[6], SIG, FC, TC, False, lo, hi, omega, load_nm, phase, ecc,
         SCS[5], W, CW, rows, P, tp, tg)


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _exact_sc(t, ln, SC, omega, phase, ecc, ratio):
    """Runout sines/cosines of lane ``ln`` (uint64) at time ``t`` (``SC`` [4 * _LW])."""
    ot = phase[ln] + omega[ln] * t
    SC[_ix(0, ln)] = math.sin(ot + ecc[_ix(1, ln)])
    SC[_ix(1, ln)] = math.cos(ot + ecc[_ix(1, ln)])
    SC[_ix(2, ln)] = math.sin(ratio * ot + ecc[_ix(3, ln)])
    SC[_ix(3, ln)] = math.cos(ratio * ot + ecc[_ix(3, ln)])


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _rotate_sc(base, ln, rot, out):
    """``out`` of lane ``ln`` = the angles of ``base`` advanced by the rotation ``rot``
    (cos, sin of the pinion and of the gear advance); all [4 * _LW]."""
    s1, c1, s2, c2 = base[_ix(0, ln)], base[_ix(1, ln)], base[_ix(2, ln)], base[_ix(3, ln)]
    out[_ix(0, ln)] = s1 * rot[_ix(0, ln)] + c1 * rot[_ix(1, ln)]
    out[_ix(1, ln)] = c1 * rot[_ix(0, ln)] - s1 * rot[_ix(1, ln)]
    out[_ix(2, ln)] = s2 * rot[_ix(2, ln)] + c2 * rot[_ix(3, ln)]
    out[_ix(3, ln)] = c2 * rot[_ix(2, ln)] - s2 * rot[_ix(3, ln)]


@njit(cache=True, fastmath=False, error_model="numpy")
def _integrate(x0, omega, load_nm, phase, ecc, rows, P, tp, tg, h, n_sub, n_steps, record_from,
               out_y1, out_states, out_forces, depth, n_lanes, angle_from, angle_every, out_angles,
               dofs, out_dofs):
    """Integrate every run, ``n_lanes`` (<= _LW) runs side by side; a run whose contact status
    changes across a step redoes that step alone by halving (``depth`` levels at most).
    ``out_angles`` [R, m, 2]: ``u1, u2`` at steps ``angle_from + i angle_every``;
    ``out_dofs [R, n, S]``: the states ``dofs [S]`` at every recorded step."""
    n_runs = x0.shape[0]
    z1 = int(P[_Z1])
    nj = int(P[_NJ])
    ratio = P[_RATIO]
    L = n_lanes
    X = np.zeros(_NS * _LW)
    XT = np.zeros(_NS * _LW)
    XO = np.zeros(_NS * _LW)
    K = np.zeros((7, _NS * _LW))
    KF = np.zeros(_NS * _LW)
    SIG = np.zeros(_LW, dtype=np.int64)
    SIG0 = np.zeros(_LW, dtype=np.int64)
    FC = np.zeros(nj * _LW)
    TC = np.zeros(nj * _LW, dtype=np.int64)
    W = np.zeros(_N_W * _LW)
    CW = np.zeros(_N_CW * nj * _LW)  # each candidate pair's piece indices and offsets
    ECC = np.zeros(5 * _LW)
    OM = np.zeros(_LW)
    TQ = np.zeros(_LW)
    PH = np.zeros(_LW)
    BASE = np.zeros(4 * _LW)  # runout sin/cos at the step start
    SCS = np.zeros((6, 4 * _LW))  # at the 6 stage times
    ROT = np.zeros((depth + 1, 6, 4 * _LW))  # advance of each stage time, per halving level
    st_t = np.empty(depth + 1)
    st_h = np.empty(depth + 1)
    st_l = np.empty(depth + 1, dtype=np.int64)
    want_states = out_states.shape[1] > 0
    n_dofs = dofs.shape[0] if out_dofs.shape[1] > 0 else 0
    want_forces = out_forces.shape[1] > 0
    n_angles = out_angles.shape[1]
    H = h / n_sub
    for r0 in range(0, n_runs, L):
        nl = min(L, n_runs - r0)
        for i_ in range(nl):
            ln = uint64(i_)
            r = r0 + i_
            for a in range(_NS):
                X[_ix(a, ln)] = x0[r, a]
            for a in range(5):
                ECC[_ix(a, ln)] = ecc[r, a]
            OM[ln], TQ[ln], PH[ln] = omega[r], load_nm[r], phase[r]
            for lv in range(depth + 1):
                for s in range(6):
                    adv = OM[ln] * _NODES[s] * H / 2.0**lv
                    ROT[lv, s, _ix(0, ln)] = math.cos(adv)
                    ROT[lv, s, _ix(1, ln)] = math.sin(adv)
                    ROT[lv, s, _ix(2, ln)] = math.cos(ratio * adv)
                    ROT[lv, s, _ix(3, ln)] = math.sin(ratio * adv)
            _exact_sc(0.0, ln, BASE, OM, PH, ECC, ratio)
        _rhs(0.0, X, K[0], SIG0, FC, TC, False, 0, nl, OM, TQ, PH, ECC, BASE, W, CW, rows, P, tp, tg)
        for n in range(n_steps):
            if n >= angle_from and (n - angle_from) % angle_every == 0:
                i_a = (n - angle_from) // angle_every
                if i_a < n_angles:
                    for i_ in range(nl):
                        out_angles[r0 + i_, i_a, 0] = X[_ix(2, uint64(i_))]
                        out_angles[r0 + i_, i_a, 1] = X[_ix(3, uint64(i_))]
            if n >= record_from:
                o = n - record_from
                for i_ in range(nl):
                    ln = uint64(i_)
                    out_y1[r0 + i_, o] = X[_ix(0, ln)]
                    for a in range(n_dofs):
                        out_dofs[r0 + i_, o, a] = X[_ix(dofs[a], ln)]
                    if want_states:
                        for a in range(_NS):
                            out_states[r0 + i_, o, a] = X[_ix(a, ln)]
                if want_forces:
                    _rhs(n * h, X, KF, SIG, FC, TC, True, 0, nl, OM, TQ, PH, ECC, BASE, W, CW, rows, P,
                         tp, tg)
                    for i_ in range(nl):
                        for a in range(z1):
                            out_forces[r0 + i_, o, a] = 0.0
                        for c in range(nj):
                            j = _ix(c, uint64(i_))
                            out_forces[r0 + i_, o, TC[j]] += FC[j]
            for s in range(n_sub):
                t = n * h + s * H
                if (n * n_sub + s) % _RESYNC == 0:
                    for i_ in range(nl):
                        _exact_sc(t, uint64(i_), BASE, OM, PH, ECC, ratio)
                for q in range(6):
                    for i_ in range(nl):
                        _rotate_sc(BASE, uint64(i_), ROT[0, q], SCS[q])
                _dp5_step(t, H, X, K, XT, XO, SIG, FC, TC, 0, nl, OM, TQ, PH, ECC, SCS, W, CW, rows, P,
                          tp, tg)
                n_changed = 0
                for i_ in range(nl):  # accept the step where the contact status is unchanged
                    if SIG[i_] == SIG0[i_] or depth == 0:
                        SIG0[i_] = SIG[i_]
                        SIG[i_] = -1  # done
                    else:
                        n_changed += 1
                for a in range(_NS):
                    for i_ in range(nl):
                        j = _ix(a, uint64(i_))
                        if SIG[i_] == -1:
                            X[j] = XO[j]
                            K[0, j] = K[6, j]
                for i_ in range(nl if n_changed > 0 else 0):
                    if SIG[i_] == -1:
                        continue
                    ln = uint64(i_)
                    # the contact status changed inside the step: redo it for this run by halving
                    top = 1
                    st_t[0], st_h[0], st_l[0] = t + 0.5 * H, 0.5 * H, 1
                    st_t[1], st_h[1], st_l[1] = t, 0.5 * H, 1
                    while top >= 0:
                        ta, ha, lv = st_t[top], st_h[top], st_l[top]
                        top -= 1
                        _exact_sc(ta, ln, SCS[0], OM, PH, ECC, ratio)
                        for q in range(1, 6):
                            _rotate_sc(SCS[0], ln, ROT[lv, q], SCS[q])
                        _dp5_step(ta, ha, X, K, XT, XO, SIG, FC, TC, i_, i_ + 1, OM, TQ, PH, ECC,
                                  SCS, W, CW, rows, P, tp, tg)
                        if SIG[i_] == SIG0[i_] or lv >= depth:
                            for a in range(_NS):
                                j = _ix(a, ln)
                                X[j] = XO[j]
                                K[0, j] = K[6, j]
                            SIG0[i_] = SIG[i_]
                        else:  # halve: the second half is done after the first
                            top += 1
                            st_t[top], st_h[top], st_l[top] = ta + 0.5 * ha, 0.5 * ha, lv + 1
                            top += 1
                            st_t[top], st_h[top], st_l[top] = ta, 0.5 * ha, lv + 1
                for i_ in range(nl):
                    _rotate_sc(BASE, uint64(i_), ROT[0, 5], BASE)
