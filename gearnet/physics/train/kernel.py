"""The compiled kernel of the gear train's fast path (:mod:`gearnet.physics.train.fast`, which
prepares its tables and parameters): the right-hand side of
:meth:`gearnet.physics.train.model.TrainModel.rhs` over a group of runs side by side, the fixed-step
Dormand-Prince 5(4) step, and the integration loop with the halving at contact changes.

The method is the single pair's (:mod:`gearnet.physics.contact.kernel`, whose Dormand-Prince
coefficients, lane layout and spline pieces it reuses): per-lane arrays flat, row ``a`` of lane
``ln`` at ``a * 8 + ln``; every mesh's candidate pairs skipped below the lower bounds of their gap
pieces; a step across which a run's contact status (per mesh: the pairs that carry force and the
back flank; the drive's torque limit) changes is redone for that run by halving.  What differs:
any number of meshes and shafts (run-time sizes), the stages of a step as one loop (one call site
of the right-hand side, which keeps the compile time short), runout sines computed directly and
only for meshes that have runout.  Everything is numba ``@njit(cache=True)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, uint64

from ..contact import kernel as _ck
from ..contact.kernel import _LW, _ix

__all__: list[str] = []

# per-mesh parameters MP[k, :] (float64): see fast._mesh_params
(_RB1, _RB2, _RATIO, _IRATIO, _MU, _PSI0, _PSIEND, _IDPSI, _DPSI, _PITCH, _IPITCH, _KBACK, _BACKLASH,
 _NJ, _Z1, _Z2, _SPEED, _PHASE0, _ROWS0, _NLAST, _HASECC) = range(21)
_N_MP = 21
# global parameters P
_NMESH, _NDOF, _KC, _CC, _DKP, _DKI, _DITAU, _DLIM, _DINT, _IBRAKE = range(10)
#: the stages of a step: row s holds the weights of K[0..5] for stage s + 1 (the last row: the
#: fifth-order solution, whose right-hand side is the next step's first stage)
_TAB = np.array([[_ck._A21, 0.0, 0.0, 0.0, 0.0, 0.0],
                 [_ck._A31, _ck._A32, 0.0, 0.0, 0.0, 0.0],
                 [_ck._A41, _ck._A42, _ck._A43, 0.0, 0.0, 0.0],
                 [_ck._A51, _ck._A52, _ck._A53, _ck._A54, 0.0, 0.0],
                 [_ck._A61, _ck._A62, _ck._A63, _ck._A64, _ck._A65, 0.0],
                 [_ck._B1, 0.0, _ck._B3, _ck._B4, _ck._B5, _ck._B6]])
_NODE = np.array([_ck._C2, _ck._C3, _ck._C4, _ck._C5, 1.0, 1.0])
# per-lane work rows of W in the right-hand side (one mesh at a time)
_W_TH1, _W_DTH, _W_BASE, _W_DD0, _W_W1, _W_WG, _W_DE1, _W_DE2, _W_JM, _W_T0, _W_G0, _W_EC = range(12)
_N_W = 12
_CW_OK, _CW_I, _CW_F, _CW_IG, _CW_FG = range(5)
_N_CW = 5
_RESYNC = 64  # steps between exact re-synchronisations of the runout rotations


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _cx(k, c, ln):
    """Flat index of row ``k`` of candidate ``c`` of lane ``ln`` (uint64) in ``CW``."""
    return uint64((c * _N_CW + k) * _LW) + ln


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _rhs(t, X, OUT, SIG, lo, hi, OMK, PHK, ECC, GOFF, load_nm, W, CW, ACC, rows, P, MP, minv, kr, cr, tp, tg, SC):
    """Right-hand side of :meth:`TrainModel.rhs` for lanes ``lo..hi-1`` at time ``t``.

    ``X``, ``OUT`` [n_state]: states in, derivatives out.  ``OMK``, ``PHK`` [meshes]: each mesh's
    pinion speed and phase; ``ECC`` [meshes * 4]: each mesh's runout, ``SC`` [meshes * 4] the sine
    and cosine of its pinion's ``PHK + OMK t + phi1`` and its gear's ``ratio (PHK + OMK t) + phi2``
    (:func:`_exact_sc`, :func:`_rotate_sc`), ``GOFF`` [meshes] its gear
    tooth at mesh 0.  ``SIG`` [meshes + 1] (int): per mesh one bit per pinion tooth whose pair
    carries force (bit 62: its back flank); the last row bit 61: the drive at its torque limit.
    ``rows``: per mesh its z1 pinion rows, then its z2 gear rows (offsets into ``tp``, ``tg``).
    """
    nm, nd = int(P[_NMESH]), int(P[_NDOF])
    nl = hi - lo
    n2 = 2 * nm
    for a in range(n2):  # the structure: bearings, couplings, motor and brake
        ka, ca = kr[a], cr[a]
        for i_ in range(nl):
            ln = uint64(lo + i_)
            ACC[_ix(a, ln)] = -ka * X[_ix(a, ln)] - ca * X[_ix(nd + a, ln)]
    for a in range(n2, nd):
        for i_ in range(nl):
            ACC[_ix(a, uint64(lo + i_))] = 0.0
    kc, cc = P[_KC], P[_CC]
    u0, un, um, ub = n2, 3 * nm, nd - 2, nd - 1
    ibrake = P[_IBRAKE]
    for i_ in range(nl):
        ln = uint64(lo + i_)
        tw_in = kc * (X[_ix(um, ln)] - X[_ix(u0, ln)]) + cc * (X[_ix(nd + um, ln)] - X[_ix(nd + u0, ln)])
        tw_out = kc * (X[_ix(ub, ln)] - X[_ix(un, ln)]) + cc * (X[_ix(nd + ub, ln)] - X[_ix(nd + un, ln)])
        ACC[_ix(u0, ln)] += tw_in
        ACC[_ix(um, ln)] += X[_ix(2 * nd + 1, ln)] - tw_in
        ACC[_ix(un, ln)] += tw_out
        ACC[_ix(ub, ln)] += -load_nm[ln] * ibrake - tw_out
    for k in range(nm):
        rb1, rb2, ratio, iratio, mu = MP[k, _RB1], MP[k, _RB2], MP[k, _RATIO], MP[k, _IRATIO], MP[k, _MU]
        psi0, psi_end, idpsi, dpsi = MP[k, _PSI0], MP[k, _PSIEND], MP[k, _IDPSI], MP[k, _DPSI]
        pitch, ipitch = MP[k, _PITCH], MP[k, _IPITCH]
        z1, z2 = int(MP[k, _Z1]), int(MP[k, _Z2])
        fz1, fz2 = MP[k, _Z1], MP[k, _Z2]
        nj = int(MP[k, _NJ])
        r0 = int(MP[k, _ROWS0])
        has_ecc = MP[k, _HASECC] != 0.0
        iyp, iyg, iup, iug = 2 * k, 2 * k + 1, n2 + k, n2 + k + 1
        for i_ in range(nl if has_ecc else 0):  # runout of mesh k (only where it has some)
            ln = uint64(lo + i_)
            # sin/cos of (nominal + u): the nominal's from SC, the small u's by their series
            u1, u2 = X[_ix(iup, ln)], X[_ix(iug, ln)]
            q1 = u1 * u1
            su1 = u1 * (1.0 - q1 * (1.0 / 6.0 - q1 * (1.0 / 120.0 - q1 * (1.0 / 5040.0))))
            cu1 = 1.0 - q1 * (0.5 - q1 * (1.0 / 24.0 - q1 * (1.0 / 720.0)))
            q2 = u2 * u2
            su2 = u2 * (1.0 - q2 * (1.0 / 6.0 - q2 * (1.0 / 120.0 - q2 * (1.0 / 5040.0))))
            cu2 = 1.0 - q2 * (0.5 - q2 * (1.0 / 24.0 - q2 * (1.0 / 720.0)))
            e1, e2 = ECC[_ix(4 * k, ln)], ECC[_ix(4 * k + 2, ln)]
            s1, c1 = SC[_ix(4 * k, ln)], SC[_ix(4 * k + 1, ln)]
            s2, c2 = SC[_ix(4 * k + 2, ln)], SC[_ix(4 * k + 3, ln)]
            W[_ix(_W_EC, ln)] = e1 * (s1 * cu1 + c1 * su1) + e2 * (s2 * cu2 + c2 * su2)
            W[_ix(_W_DE1, ln)] = e1 * (c1 * cu1 - s1 * su1)
            W[_ix(_W_DE2, ln)] = e2 * (c2 * cu2 - s2 * su2)
        for i_ in range(nl):  # kinematics of mesh k
            ln = uint64(lo + i_)
            u1, u2 = X[_ix(iup, ln)], X[_ix(iug, ln)]
            om = OMK[_ix(k, ln)]
            ot = PHK[_ix(k, ln)] + om * t
            th1 = ot + u1
            w1r, w2r = X[_ix(nd + iup, ln)], X[_ix(nd + iug, ln)]
            ecc_d, de1, de2 = 0.0, 0.0, 0.0
            if has_ecc:
                ecc_d, de1, de2 = W[_ix(_W_EC, ln)], W[_ix(_W_DE1, ln)], W[_ix(_W_DE2, ln)]
            delta = rb1 * u1 - rb2 * u2 - X[_ix(iyp, ln)] + X[_ix(iyg, ln)]
            ddelta = rb1 * w1r - rb2 * w2r - X[_ix(nd + iyp, ln)] + X[_ix(nd + iyg, ln)]
            w1 = om + w1r
            W[_ix(_W_TH1, ln)] = th1
            W[_ix(_W_DTH, ln)] = u2 * iratio - u1
            W[_ix(_W_BASE, ln)] = delta - ecc_d
            W[_ix(_W_DD0, ln)] = ddelta - de1 * w1 - de2 * (ratio * om + w2r)
            W[_ix(_W_W1, ln)] = w1
            W[_ix(_W_WG, ln)] = om + w2r * iratio
            W[_ix(_W_DE1, ln)] = de1
            W[_ix(_W_DE2, ln)] = de2
            jm = np.floor((th1 - psi0) * ipitch)
            W[_ix(_W_JM, ln)] = jm
            W[_ix(_W_T0, ln)] = jm - fz1 * np.floor(jm / fz1)
            jg = jm + GOFF[_ix(k, ln)]
            W[_ix(_W_G0, ln)] = jg - fz2 * np.floor(jg / fz2)
        n_last_f = MP[k, _NLAST]
        for c in range(nj):  # where each candidate pair lies in the tables
            for i_ in range(nl):
                ln = uint64(lo + i_)
                psi1 = W[_ix(_W_TH1, ln)] - (W[_ix(_W_JM, ln)] - c) * pitch
                psig = psi1 + W[_ix(_W_DTH, ln)]
                inside = (psi1 < psi_end) & (psig > psi0) & (psig < psi_end)
                CW[_cx(_CW_OK, c, ln)] = 1.0 if inside else 0.0
                u = (psi1 - psi0) * idpsi
                iu = min(np.trunc(u), n_last_f)
                CW[_cx(_CW_I, c, ln)] = iu
                CW[_cx(_CW_F, c, ln)] = (u - iu) * dpsi
                ug = (psig - psi0) * idpsi
                igu = min(np.trunc(ug), n_last_f)
                CW[_cx(_CW_IG, c, ln)] = igu
                CW[_cx(_CW_FG, c, ln)] = (ug - igu) * dpsi
        kb, backlash = MP[k, _KBACK], MP[k, _BACKLASH]
        for i_ in range(nl):  # candidate pairs, back flank, the mesh's generalised forces
            ln = uint64(lo + i_)
            base, dd0 = W[_ix(_W_BASE, ln)], W[_ix(_W_DD0, ln)]
            w1, wg = W[_ix(_W_W1, ln)], W[_ix(_W_WG, ln)]
            de1, de2 = W[_ix(_W_DE1, ln)], W[_ix(_W_DE2, ln)]
            t0, g0 = int(W[_ix(_W_T0, ln)]), int(W[_ix(_W_G0, ln)])
            ft, tq1, tq2 = 0.0, 0.0, 0.0
            sig = 0
            for c in range(nj):
                if CW[_cx(_CW_OK, c, ln)] == 0.0:
                    continue
                tooth = t0 - c
                if tooth < 0:
                    tooth += z1
                gtooth = g0 - c
                if gtooth < 0:
                    gtooth += z2
                r = uint64(rows[uint64(r0 + tooth)])
                rg = uint64(rows[uint64(r0 + z1 + gtooth)])
                i = uint64(CW[_cx(_CW_I, c, ln)])
                f = CW[_cx(_CW_F, c, ln)]
                ig = uint64(CW[_cx(_CW_IG, c, ln)])
                fg = CW[_cx(_CW_FG, c, ln)]
                if base <= tp[r, i, 8] + tg[rg, ig, 4]:
                    continue  # below the pieces' lower bounds: cannot touch (exact)
                gp = ((tp[r, i, 0] * f + tp[r, i, 1]) * f + tp[r, i, 2]) * f + tp[r, i, 3]
                gg = ((tg[rg, ig, 0] * fg + tg[rg, ig, 1]) * fg + tg[rg, ig, 2]) * fg + tg[rg, ig, 3]
                d = base - gp - gg
                if d > 0.0:
                    dgp = (3.0 * tp[r, i, 0] * f + 2.0 * tp[r, i, 1]) * f + tp[r, i, 2]
                    dgg = (3.0 * tg[rg, ig, 0] * fg + 2.0 * tg[rg, ig, 1]) * fg + tg[rg, ig, 2]
                    kk = ((tp[r, i, 4] * f + tp[r, i, 5]) * f + tp[r, i, 6]) * f + tp[r, i, 7]
                    dk = (3.0 * tp[r, i, 4] * f + 2.0 * tp[r, i, 5]) * f + tp[r, i, 6]
                    fj = kk * d + mu * kk * (dd0 - dgp * w1 - dgg * wg)
                    if fj > 0.0:
                        sig |= 1 << tooth
                    else:
                        fj = 0.0
                    ft += fj
                    tq1 += fj * (rb1 - dgp - de1) + 0.5 * dk * d * d
                    tq2 += fj * (-rb2 - dgg * iratio - de2)
            ddelta = (rb1 * X[_ix(nd + iup, ln)] - rb2 * X[_ix(nd + iug, ln)] - X[_ix(nd + iyp, ln)]
                      + X[_ix(nd + iyg, ln)])
            db = -base - backlash
            fbr = kb * db - mu * kb * ddelta
            fb = fbr if (db > 0.0) & (fbr >= 0.0) else 0.0
            if fb > 0.0:
                sig |= 1 << 62
            SIG[_ix(k, ln)] = sig
            fm = ft - fb
            ACC[_ix(iyp, ln)] += fm
            ACC[_ix(iyg, ln)] -= fm
            ACC[_ix(iup, ln)] += fb * rb1 - tq1
            ACC[_ix(iug, ln)] += -(tq2 + fb * rb2)
    dkp, dki, ditau, dlim, dint = P[_DKP], P[_DKI], P[_DITAU], P[_DLIM], P[_DINT]
    for a in range(nd):  # velocities, accelerations, the drive
        ia = minv[a]
        for i_ in range(nl):
            ln = uint64(lo + i_)
            OUT[_ix(a, ln)] = X[_ix(nd + a, ln)]
            OUT[_ix(nd + a, ln)] = ACC[_ix(a, ln)] * ia
    for i_ in range(nl):
        ln = uint64(lo + i_)
        err = -X[_ix(2 * nd - 2, ln)]  # the motor's relative speed
        cmd = dkp * err + dki * X[_ix(2 * nd, ln)]
        dz = dint * err
        sig = 0
        if cmd > dlim or cmd < -dlim:
            cmd = dlim if cmd > 0.0 else -dlim
            sig = 1 << 61
            if err * cmd > 0.0:
                dz = 0.0
        SIG[_ix(nm, ln)] = sig
        OUT[_ix(2 * nd, ln)] = dz
        OUT[_ix(2 * nd + 1, ln)] = (cmd - X[_ix(2 * nd + 1, ln)]) * ditau


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _step(t, H, X, K, XT, XO, SIG, lo, hi, OMK, PHK, ECC, GOFF, load_nm, W, CW, ACC, rows, P, MP, minv,
          kr, cr, tp, tg, SCS):
    """One Dormand-Prince step of lanes ``lo..hi-1`` from ``(t, X)`` with ``K[0] = f(t, X)``:
    ``XO`` the fifth-order solution at ``t + H``, ``K[6] = f(t + H, XO)``, ``SIG`` its status;
    ``SCS [6, meshes * 4]``: the runout sines and cosines at the 6 stage times."""
    ns = X.shape[0] // _LW
    nl = hi - lo
    for s in range(6):
        XS = XO if s == 5 else XT  # the last stage is the fifth-order solution
        b0, b1, b2, b3, b4, b5 = _TAB[s, 0], _TAB[s, 1], _TAB[s, 2], _TAB[s, 3], _TAB[s, 4], _TAB[s, 5]
        for a in range(ns):
            for i_ in range(nl):
                j = _ix(a, uint64(lo + i_))
                acc = b0 * K[0, j]
                if s > 0:
                    acc = acc + b1 * K[1, j]
                if s > 1:
                    acc = acc + b2 * K[2, j]
                if s > 2:
                    acc = acc + b3 * K[3, j]
                if s > 3:
                    acc = acc + b4 * K[4, j]
                if s > 4:
                    acc = acc + b5 * K[5, j]
                XS[j] = X[j] + H * acc
        _rhs(t + _NODE[s] * H, XS, K[s + 1], SIG, lo, hi, OMK, PHK, ECC, GOFF, load_nm, W, CW, ACC, rows, P, MP,
             minv, kr, cr, tp, tg, SCS[s])


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _exact_sc(t, ln, SC, OMK, PHK, ECC, MP, nm):
    """Runout sines and cosines of lane ``ln`` (uint64) at time ``t`` for every mesh with runout."""
    for k in range(nm):
        if MP[k, _HASECC] != 0.0:
            ot = PHK[_ix(k, ln)] + OMK[_ix(k, ln)] * t
            a1 = ot + ECC[_ix(4 * k + 1, ln)]
            a2 = MP[k, _RATIO] * ot + ECC[_ix(4 * k + 3, ln)]
            SC[_ix(4 * k, ln)] = math.sin(a1)
            SC[_ix(4 * k + 1, ln)] = math.cos(a1)
            SC[_ix(4 * k + 2, ln)] = math.sin(a2)
            SC[_ix(4 * k + 3, ln)] = math.cos(a2)


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _rotate_sc(base, ln, rot, out, nm):
    """``out`` of lane ``ln`` = the angles of ``base`` advanced by the rotations ``rot`` (cos, sin of
    each mesh's pinion advance, then of its gear's), all [meshes * 4]."""
    for k in range(nm):
        s1, c1 = base[_ix(4 * k, ln)], base[_ix(4 * k + 1, ln)]
        s2, c2 = base[_ix(4 * k + 2, ln)], base[_ix(4 * k + 3, ln)]
        r1c, r1s = rot[_ix(4 * k, ln)], rot[_ix(4 * k + 1, ln)]
        r2c, r2s = rot[_ix(4 * k + 2, ln)], rot[_ix(4 * k + 3, ln)]
        out[_ix(4 * k, ln)] = s1 * r1c + c1 * r1s
        out[_ix(4 * k + 1, ln)] = c1 * r1c - s1 * r1s
        out[_ix(4 * k + 2, ln)] = s2 * r2c + c2 * r2s
        out[_ix(4 * k + 3, ln)] = c2 * r2c - s2 * r2s


@njit(cache=True, fastmath=False, error_model="numpy", inline="always")
def _changed(SIG, SIG0, ln, nm):
    """Whether any row of lane ``ln``'s contact status differs from its step start's."""
    for k in range(nm + 1):
        if SIG[_ix(k, ln)] != SIG0[_ix(k, ln)]:
            return True
    return False


@njit(cache=True, fastmath=False, error_model="numpy")
def _integrate(x0, omk, phk, ecc, goff, load_nm, rows, P, MP, minv, kr, cr, tp, tg, h, n_sub, n_steps,
               record_from, out_y1, out_states, depth, n_lanes, angle_from, angle_every, out_angles, dofs,
               out_dofs):
    """Integrate every run, ``n_lanes`` (<= 8) side by side; a run whose contact status changes
    across a step redoes it alone by halving (``depth`` levels at most).  ``out_angles``
    [R, m, shafts]: each shaft's ``u`` at steps ``angle_from + i angle_every``; ``out_dofs``
    [R, n, S]: the states ``dofs`` at every recorded step."""
    n_runs, ns = x0.shape
    nm, nd = int(P[_NMESH]), int(P[_NDOF])
    njmax = 1
    for k in range(nm):
        njmax = max(njmax, int(MP[k, _NJ]))
    L = n_lanes
    X = np.zeros(ns * _LW)
    XT = np.zeros(ns * _LW)
    XO = np.zeros(ns * _LW)
    K = np.zeros((7, ns * _LW))
    SIG = np.zeros((nm + 1) * _LW, dtype=np.int64)
    SIG0 = np.zeros((nm + 1) * _LW, dtype=np.int64)
    DONE = np.zeros(_LW, dtype=np.bool_)
    W = np.zeros(_N_W * _LW)
    CW = np.zeros(_N_CW * njmax * _LW)
    ACC = np.zeros(nd * _LW)
    OMK = np.zeros(nm * _LW)
    PHK = np.zeros(nm * _LW)
    ECC = np.zeros(4 * nm * _LW)
    GOFF = np.zeros(nm * _LW)
    TQ = np.zeros(_LW)
    any_ecc = False
    for k in range(nm):
        any_ecc = any_ecc or MP[k, _HASECC] != 0.0
    BASE = np.zeros(4 * nm * _LW)  # runout sines and cosines at the step's start
    HB = np.zeros(4 * nm * _LW)  # at a halving sub-step's start
    SCS = np.zeros((6, 4 * nm * _LW))  # at its 6 stage times
    ROT = np.zeros((depth + 1, 6, 4 * nm * _LW))  # the advance of each stage time, per halving level
    st_t = np.empty(depth + 1)
    st_h = np.empty(depth + 1)
    st_l = np.empty(depth + 1, dtype=np.int64)
    want_states = out_states.shape[1] > 0
    n_dofs = dofs.shape[0] if out_dofs.shape[1] > 0 else 0
    n_angles = out_angles.shape[1]
    n_shafts = nm + 1
    H = h / n_sub
    for g0 in range(0, n_runs, L):
        nl = min(L, n_runs - g0)
        for i_ in range(nl):
            ln = uint64(i_)
            r = g0 + i_
            for a in range(ns):
                X[_ix(a, ln)] = x0[r, a]
            for k in range(nm):
                OMK[_ix(k, ln)] = omk[r, k]
                PHK[_ix(k, ln)] = phk[r, k]
                GOFF[_ix(k, ln)] = goff[r, k]
                for e in range(4):
                    ECC[_ix(4 * k + e, ln)] = ecc[r, 4 * k + e]
            TQ[ln] = load_nm[r]
            for lv in range(depth + 1):
                for s in range(6):
                    for k in range(nm):
                        adv = OMK[_ix(k, ln)] * _NODE[s] * H / 2.0**lv
                        ROT[lv, s, _ix(4 * k, ln)] = math.cos(adv)
                        ROT[lv, s, _ix(4 * k + 1, ln)] = math.sin(adv)
                        ROT[lv, s, _ix(4 * k + 2, ln)] = math.cos(MP[k, _RATIO] * adv)
                        ROT[lv, s, _ix(4 * k + 3, ln)] = math.sin(MP[k, _RATIO] * adv)
            _exact_sc(0.0, ln, BASE, OMK, PHK, ECC, MP, nm)
        _rhs(0.0, X, K[0], SIG0, 0, nl, OMK, PHK, ECC, GOFF, TQ, W, CW, ACC, rows, P, MP, minv, kr, cr, tp, tg,
             BASE)
        for n in range(n_steps):
            if n >= angle_from and (n - angle_from) % angle_every == 0:
                i_a = (n - angle_from) // angle_every
                if i_a < n_angles:
                    for i_ in range(nl):
                        for s in range(n_shafts):
                            out_angles[g0 + i_, i_a, s] = X[_ix(2 * nm + s, uint64(i_))]
            if n >= record_from:
                o = n - record_from
                for i_ in range(nl):
                    ln = uint64(i_)
                    out_y1[g0 + i_, o] = X[_ix(0, ln)]
                    for a in range(n_dofs):
                        out_dofs[g0 + i_, o, a] = X[_ix(dofs[a], ln)]
                    if want_states:
                        for a in range(ns):
                            out_states[g0 + i_, o, a] = X[_ix(a, ln)]
            for s in range(n_sub):
                t = n * h + s * H
                if any_ecc:  # the nominal angles rotated on, exact every _RESYNC steps
                    for i_ in range(nl):
                        if (n * n_sub + s) % _RESYNC == 0:
                            _exact_sc(t, uint64(i_), BASE, OMK, PHK, ECC, MP, nm)
                        for q in range(6):
                            _rotate_sc(BASE, uint64(i_), ROT[0, q], SCS[q], nm)
                _step(t, H, X, K, XT, XO, SIG, 0, nl, OMK, PHK, ECC, GOFF, TQ, W, CW, ACC, rows, P, MP, minv,
                      kr, cr, tp, tg, SCS)
                n_changed = 0
                for i_ in range(nl):  # accept the step where the contact status is unchanged
                    ln = uint64(i_)
                    DONE[i_] = depth == 0 or not _changed(SIG, SIG0, ln, nm)
                    if DONE[i_]:
                        for k in range(nm + 1):
                            SIG0[_ix(k, ln)] = SIG[_ix(k, ln)]
                    else:
                        n_changed += 1
                for a in range(ns):
                    for i_ in range(nl):
                        j = _ix(a, uint64(i_))
                        if DONE[i_]:
                            X[j] = XO[j]
                            K[0, j] = K[6, j]
                for i_ in range(nl if n_changed > 0 else 0):
                    if DONE[i_]:
                        continue
                    ln = uint64(i_)
                    top = 1
                    st_t[0], st_h[0], st_l[0] = t + 0.5 * H, 0.5 * H, 1
                    st_t[1], st_h[1], st_l[1] = t, 0.5 * H, 1
                    while top >= 0:
                        ta, ha, lv = st_t[top], st_h[top], st_l[top]
                        top -= 1
                        if any_ecc:
                            _exact_sc(ta, ln, HB, OMK, PHK, ECC, MP, nm)
                            for q in range(6):
                                _rotate_sc(HB, ln, ROT[lv, q], SCS[q], nm)
                        _step(ta, ha, X, K, XT, XO, SIG, i_, i_ + 1, OMK, PHK, ECC, GOFF, TQ, W, CW, ACC, rows, P,
                              MP, minv, kr, cr, tp, tg, SCS)
                        if lv >= depth or not _changed(SIG, SIG0, ln, nm):
                            for a in range(ns):
                                j = _ix(a, ln)
                                X[j] = XO[j]
                                K[0, j] = K[6, j]
                            for k in range(nm + 1):
                                SIG0[_ix(k, ln)] = SIG[_ix(k, ln)]
                        else:  # halve: the second half is done after the first
                            top += 1
                            st_t[top], st_h[top], st_l[top] = ta + 0.5 * ha, 0.5 * ha, lv + 1
                            top += 1
                            st_t[top], st_h[top], st_l[top] = ta, 0.5 * ha, lv + 1
                for i_ in range(nl if any_ecc else 0):  # the step's end
                    _rotate_sc(BASE, uint64(i_), ROT[0, 5], BASE, nm)
