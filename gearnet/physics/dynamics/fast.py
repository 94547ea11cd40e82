"""The linear-mesh model's production solver: exact-exponential (Magnus) stepping of many runs.

:class:`FastSolver` advances all runs of a batch that share a stiffness table and a speed with
shared step matrices (see :mod:`gearnet.physics.dynamics.model` for the model and the reference
solver it is tested against, ``tests/test_dynamics.py``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import scipy.linalg

from .model import N_DOF, N_STATE, GearboxModel, StiffnessTable

__all__ = ["FastSolver", "LinearRun", "prefix_products"]


class LinearRun(NamedTuple):
    """What :meth:`FastSolver.simulate` returns: the outputs asked for, ``[R, n]`` (``[R, n, k]``
    for the state outputs); those not asked for are None."""

    accel: np.ndarray | None
    """The pinion's vertical acceleration ``y1''`` [m/s^2]."""
    deflection: np.ndarray | None
    """The mesh deflection [m]."""
    pinion_y: np.ndarray | None
    """The pinion's vertical displacement ``y1`` [m]."""
    states: np.ndarray | None
    """The 12 mechanical states, ``[R, n, 12]``."""
    bearing_states: np.ndarray | None
    """``y1, y2, y1', y2'`` (the bearings' forces on the housing), ``[R, n, 4]``."""


# ------------------------------------------------------------------------------------------
# Fast solver
# ------------------------------------------------------------------------------------------
class FastSolver:
    """Exact-exponential (Magnus) stepping of many runs at once (see the module docstring).

    Over one internal step ``h`` the nominal-angle stiffness ``k(t)`` is a known piecewise-linear
    function.  With ``A(t) = A0 + k(t) D`` every commutator is ``(k2 - k1) [A0, D]``, so the
    4th-order Magnus exponent is exactly ``h (A0 + kbar D) + c2 [A0, D]`` with two scalars per
    step: the step mean ``kbar`` and ``c2 = 1/2 int int_{t2<t1} (k(t2) - k(t1))``.  The step
    matrix ``expm(h A(kbar)) + c2 L(h A(kbar), [A0, D])`` (``L`` the Frechet derivative of expm,
    first order in the small c2) is a piecewise Chebyshev polynomial in ``kbar`` fitted to exact
    ``scipy.linalg.expm`` / ``expm_frechet`` values.  Runs that share stiffness table and speed
    share the step matrices, so each step is one [R, 13] x [13, 13] product (lock-step).

    Parameters
    ----------
    model : the gearbox model.
    fs_internal_hz : internal rate; step ``h = 1/fs_internal_hz``.
    k_max_n_per_m : upper end of the stiffness range covered (``[0, k_max]``).
    tol : truncation tolerance of the series, relative to each matrix entry's scale.
    kink_substeps : a step that contains a kink of k_t (tooth-pair entry/exit) is the product of
        this many Magnus steps of ``h / kink_substeps`` (1: no sub-stepping).
    """

    def __init__(self, model: GearboxModel, fs_internal_hz: float, k_max_n_per_m: float,
                 tol: float = 1e-11, terms_per_piece: int = 24, kink_substeps: int = 8) -> None:
        if not (math.isfinite(k_max_n_per_m) and k_max_n_per_m > 0):
            raise ValueError(f"k_max_n_per_m = {k_max_n_per_m!r}: expected a finite value > 0")
        if not (math.isfinite(fs_internal_hz) and fs_internal_hz > 0):
            raise ValueError(f"fs_internal_hz = {fs_internal_hz!r}: expected a finite value > 0")
        if isinstance(kink_substeps, bool) or int(kink_substeps) != kink_substeps or kink_substeps < 1:
            raise ValueError(f"kink_substeps = {kink_substeps!r}: expected an integer >= 1")
        self.kink_substeps = int(kink_substeps)
        self._sub: FastSolver | None = None
        self._tol, self._terms = tol, terms_per_piece
        self.model = model
        self.fs_internal_hz = float(fs_internal_hz)
        self.h = 1.0 / self.fs_internal_hz
        self.k_lo, self.k_hi = 0.0, float(k_max_n_per_m)
        n = N_STATE + 1
        a0 = np.zeros((n, n))
        a0[:N_STATE, :N_STATE] = model.state_matrix(0.0)
        a0[:N_STATE, N_STATE] = model.input_vector(1.0)
        d = np.zeros((n, n))
        d[:N_STATE, :N_STATE] = model.state_matrix(1.0) - model.state_matrix(0.0)
        self._a0, self._d = a0, d
        self._comm = a0 @ d - d @ a0
        # diagonal similarity T that balances h A (expm is accurate relative to the norm only)
        _, (scale, _) = scipy.linalg.matrix_balance(
            (a0 + 0.5 * k_max_n_per_m * d) * self.h, permute=False, separate=True)
        self._balance = scale  # X_balanced = T^-1 X T with T = diag(scale)
        self.pieces, self.coef_e, self.coef_f = self._fit(tol, terms_per_piece)
        self.n_terms = self.coef_e.shape[1]
        n = N_STATE + 1
        self._stacked = np.concatenate(
            [self.coef_e.reshape(self.pieces, self.n_terms, n * n),
             self.coef_f.reshape(self.pieces, self.n_terms, n * n)], axis=1)  # [P, 2M, 169]

    # -- exact step matrices -----------------------------------------------------------------
    def exact_step_matrices(self, k_n_per_m) -> tuple[np.ndarray, np.ndarray]:
        """``E = expm(h A(k))`` and ``F = L(h A(k), [A0, D])`` (augmented, unit torque)."""
        k = np.atleast_1d(np.asarray(k_n_per_m, dtype=float))
        t = self._balance
        xs = (self._a0 + k[:, None, None] * self._d) * self.h * (1.0 / t)[:, None] * t[None, :]
        cs = self._comm * (1.0 / t)[:, None] * t[None, :]
        f = np.empty_like(xs)
        for i in range(k.size):
            f[i] = scipy.linalg.expm_frechet(xs[i], cs, compute_expm=False)
        back = t[:, None] * (1.0 / t)[None, :]
        # expm itself without balancing: scipy's expm is the more accurate one here (checked
        # against a one-step DOP853/Radau solve at rtol 1e-13, tests/test_dynamics.py)
        e = scipy.linalg.expm((self._a0 + k[:, None, None] * self._d) * self.h)
        return e, f * back

    def _fit(self, tol: float, terms: int):
        nodes = 2 * terms
        j = np.arange(nodes)
        s = np.cos(np.pi * (j + 0.5) / nodes)
        tm = np.cos(np.outer(np.arange(terms), np.pi * (j + 0.5) / nodes))
        pieces = 1
        while True:
            edges = np.linspace(self.k_lo, self.k_hi, pieces + 1)
            ce = np.empty((pieces, terms, N_STATE + 1, N_STATE + 1))
            cf = np.empty_like(ce)
            ok = True
            for p in range(pieces):
                k = 0.5 * (edges[p] + edges[p + 1]) + 0.5 * (edges[p + 1] - edges[p]) * s
                e, f = self.exact_step_matrices(k)
                t = self._balance
                to_bal = (1.0 / t)[:, None] * t[None, :]
                for out, vals in ((ce, e), (cf, f)):
                    c = (2.0 / nodes) * np.einsum("mj,jab->mab", tm, vals)
                    c[0] *= 0.5
                    # the last third of the series must be negligible (balanced coordinates)
                    cb = np.abs(c[2 * terms // 3:]) * to_bal
                    ok &= bool(cb.max() <= tol * np.abs(vals * to_bal).max())
                    out[p] = c
                if not ok:
                    break
            if ok:
                break
            pieces *= 2
            if pieces > 256:
                raise RuntimeError(f"FastSolver: step matrices not resolved (h = {self.h:.3g} s)")
        used = 2 * terms // 3
        ce, cf = ce[:, :used].copy(), cf[:, :used].copy()
        ce[:, :, N_STATE, :] = 0.0  # augmented row [0 ... 0 1] exactly
        ce[:, 0, N_STATE, N_STATE] = 1.0
        cf[:, :, N_STATE, :] = 0.0
        return pieces, ce, cf

    def step_matrix(self, kbar, c2=0.0) -> np.ndarray:
        """Step matrices from the polynomial for step means ``kbar`` and Magnus scalars ``c2``."""
        kbar = np.atleast_1d(np.asarray(kbar, dtype=float))
        c2 = np.broadcast_to(np.asarray(c2, dtype=float), kbar.shape)
        width = (self.k_hi - self.k_lo) / self.pieces
        if np.any(kbar < self.k_lo - 1e-9 * width) or np.any(kbar > self.k_hi + 1e-9 * width):
            raise ValueError(f"stiffness outside [0, {self.k_hi:.6g}] N/m covered by the solver")
        u = (kbar - self.k_lo) / width
        piece = np.clip(u.astype(np.int64), 0, self.pieces - 1)
        sx = 2.0 * (u - piece) - 1.0
        cheb = np.cos(np.arange(self.n_terms)[None, :] * np.arccos(np.clip(sx, -1, 1))[:, None])
        basis = np.concatenate([cheb, c2[:, None] * cheb], axis=1)  # [L, 2M]
        n = N_STATE + 1
        out = np.empty((kbar.size, n * n))
        for p in np.unique(piece):
            sel = piece == p
            out[sel] = basis[sel] @ self._stacked[p]
        return out.reshape(kbar.size, n, n)

    # -- simulation ----------------------------------------------------------------------------
    def step_matrices(self, table: StiffnessTable, theta0_rad: np.ndarray, dtheta_rad: float,
                      omega: float) -> np.ndarray:
        """Augmented step matrices ``Phi_n`` (``x_{n+1} = Phi_n x_n``) for the steps starting at
        nominal pinion angles ``theta0_rad`` (one step = ``dtheta_rad`` = ``omega h``; ``omega``: the
        pinion speed [rad/s]).

        A step that contains a kink of k_t (tooth-pair entry or exit, :meth:`StiffnessTable.kinks_in`)
        is the product of ``kink_substeps`` Magnus steps of ``h / kink_substeps``: the Magnus
        truncation error of a step across a kink depends on where in the step the kink falls,
        which differs from tooth to tooth when the mesh period is not a whole number of steps.
        """
        theta0 = np.asarray(theta0_rad, dtype=float)
        kbar, j2 = table.step_stats(theta0, dtheta_rad)
        phis = self.step_matrix(kbar, j2 / omega**2)
        s = self.kink_substeps
        if s > 1:
            sel = np.flatnonzero(table.kinks_in(theta0, dtheta_rad) > 0)
            if sel.size:
                sub = self._sub_solver()
                th = theta0[sel][:, None] + (dtheta_rad / s) * np.arange(s)
                kb, jj = table.step_stats(th.ravel(), dtheta_rad / s)
                m = sub.step_matrix(kb, jj / omega**2).reshape(sel.size, s, N_STATE + 1,
                                                                     N_STATE + 1)
                prod = m[:, 0]
                for i in range(1, s):
                    prod = m[:, i] @ prod
                phis[sel] = prod
        return phis

    def _sub_solver(self) -> FastSolver:
        if self._sub is None:
            self._sub = FastSolver(self.model, self.fs_internal_hz * self.kink_substeps,
                                   self.k_hi, tol=self._tol, terms_per_piece=self._terms,
                                   kink_substeps=1)
        return self._sub

    def output_rows(self, outputs) -> tuple[np.ndarray, np.ndarray, dict[str, slice]]:
        """Linear read-outs of the augmented state: output ``= (R0 + k_t R1) x`` at unit torque.

        ``accel`` = ``y1''`` (needs the point stiffness k_t), ``deflection`` = mesh deflection,
        ``pinion_y`` = ``y1``, ``states`` = the 12 states, ``bearing_states`` = ``y1, y2, y1',
        y2'``.  Returns ``R0, R1 [n_rows, 13]`` and
        the row slice of each output.
        """
        p = self.model.params
        n = N_STATE + 1
        r0, r1, where = [], [], {}
        for name in outputs:
            if name in where:
                continue
            lo = len(r0)
            if name == "accel":
                a0 = np.zeros(n)
                a0[0] = -p.bearing_stiffness_n_per_m / p.mass_pinion_kg
                a0[N_DOF] = -p.bearing_damping_n_s_per_m / p.mass_pinion_kg
                a1 = np.zeros(n)
                a1[:N_DOF] = self.model.w / p.mass_pinion_kg
                a1[N_DOF:N_STATE] = p.mesh_damping_s * self.model.w / p.mass_pinion_kg
                r0.append(a0)
                r1.append(a1)
            elif name == "deflection":
                row = np.zeros(n)
                row[:N_DOF] = self.model.w
                r0.append(row)
                r1.append(np.zeros(n))
            elif name == "pinion_y":
                row = np.zeros(n)
                row[0] = 1.0
                r0.append(row)
                r1.append(np.zeros(n))
            elif name == "states":
                r0.extend(np.eye(n)[:N_STATE])
                r1.extend(np.zeros((N_STATE, n)))
            elif name == "bearing_states":  # y1, y2, y1', y2': the bearings' forces on the housing
                r0.extend(np.eye(n)[[0, 1, N_DOF, N_DOF + 1]])
                r1.extend(np.zeros((4, n)))
            else:
                raise ValueError(f"unknown output {name!r}: expected accel, deflection, "
                                 f"pinion_y, states or bearing_states")
            where[name] = slice(lo, len(r0))
        return np.array(r0), np.array(r1), where

    def simulate(self, table: StiffnessTable, *, speed_rpm: float, load_nm, phase_rad,
                 n_steps: int, record_from: int = 0, outputs=("accel",), method: str = "auto",
                 block_steps: int = 1024, dtype=np.float64) -> LinearRun:
        """Simulate R runs that share ``table`` and ``speed_rpm`` for ``n_steps`` steps each.

        Each run starts from its static equilibrium at its own initial pinion angle
        ``phase_rad[r]`` (rounded to whole steps, :func:`quantize_phase`) with nominal speeds;
        the response is linear in the torque, so runs are computed for 1 N m and scaled by
        ``load_nm[r]``.  Run r starts at global step ``phase_r / (Omega h)`` so that all runs see
        the same step matrix at every global step.  Returns a :class:`LinearRun` holding the
        ``outputs`` asked for (default ``accel``, ``y1''`` in m/s^2 at ``t = (record_from + i) h``;
        ``deflection``, m; ``pinion_y``, ``y1``, m; ``states`` [R, n, 12]; ``bearing_states``
        [R, n, 4]), ``n = n_steps - record_from``; the others are None.

        ``method``: ``"periodic"`` needs a whole number P of steps per revolution
        (``fs_internal_hz * 60 / speed_rpm``); the step matrices then repeat every P steps and the
        runs are advanced a revolution at a time with the composed one-revolution map, the samples
        inside the revolutions being linear read-outs of the revolution-start states (see
        docs/physics.md).  ``"lockstep"`` steps all runs together, one [R, 13] x [13, 13] product
        per step (any speed).  ``"auto"`` (default) takes ``"periodic"`` where it applies.  Both
        give the same result to rounding.
        """
        phase = np.atleast_1d(np.asarray(phase_rad, dtype=float))
        n_runs = phase.size
        load = np.broadcast_to(np.asarray(load_nm, dtype=float), (n_runs,))
        if not (math.isfinite(speed_rpm) and speed_rpm > 0):
            raise ValueError(f"speed_rpm = {speed_rpm!r}: expected a finite value > 0")
        if not 0 <= record_from < n_steps:
            raise ValueError(f"record_from = {record_from}: expected 0 <= record_from < n_steps = {n_steps}")
        if method not in ("auto", "periodic", "lockstep"):
            raise ValueError(f"method = {method!r}: expected 'auto', 'periodic' or 'lockstep'")
        r0, r1, where = self.output_rows(outputs)
        omega = 2 * np.pi * speed_rpm / 60.0
        dtheta = omega * self.h
        steps_per_rev = self.fs_internal_hz * 60.0 / speed_rpm
        period = int(round(steps_per_rev))
        periodic_ok = abs(steps_per_rev - period) <= 1e-9 * steps_per_rev
        if method == "periodic" and not periodic_ok:
            raise ValueError(f"method = 'periodic' needs a whole number of steps per revolution: "
                             f"fs_internal_hz * 60 / speed_rpm = {steps_per_rev!r}")
        if periodic_ok:  # exactly P steps per revolution: theta_n = (n mod P) * 2 pi / P
            dtheta = 2 * np.pi / period
        start = np.rint(np.mod(phase, 2 * np.pi) / dtheta).astype(np.int64)
        if periodic_ok:
            start = np.mod(start, period)
        x0 = np.zeros((n_runs, N_STATE + 1))
        for r in range(n_runs):
            x0[r, :N_STATE] = self.model.static_state(table.start_stiffness(start[r] * dtheta), 1.0)
            x0[r, N_STATE] = 1.0
        if periodic_ok and method != "lockstep":
            vals = self._periodic(table, omega, dtheta, period, start, x0, n_steps, record_from,
                                  r0, r1, block_steps)
        else:
            vals = self._lockstep(table, omega, dtheta, start, x0, n_steps, record_from, r0, r1,
                                  start.max() + n_steps, block_steps,
                                  period=period if periodic_ok else None)[0]
        vals *= load[:, None, None]
        res = {}
        for name in outputs:
            v = vals[:, :, where[name]]
            res[name] = (v if name in ("states", "bearing_states") else v[:, :, 0]).astype(dtype, copy=False)
        return LinearRun(**{name: res.get(name) for name in LinearRun._fields})

    def _lockstep(self, table, omega, dtheta, start, x0, n_steps, record_from, r0, r1, g_end,
                  block_steps, phis_of=None, period=None):
        """Step all runs together over global steps ``[0, g_end)``; returns the read-outs of the
        recorded steps that fall in that range ``[R, n_out, rows]`` and the states at ``g_end``."""
        n_runs = start.size
        n_out = n_steps - record_from
        vals = np.zeros((n_runs, n_out, r0.shape[0]))
        order = np.argsort(start, kind="stable")
        x = np.zeros((n_runs, N_STATE + 1))
        hist = np.empty((block_steps, n_runs, N_STATE + 1))
        ptr = 0
        for g0 in range(0, g_end, block_steps):
            g = np.arange(g0, min(g0 + block_steps, g_end))
            theta = (g if period is None else g % period) * dtheta
            phis = (self.step_matrices(table, theta, dtheta, omega) if phis_of is None
                    else phis_of(g0, g0 + g.size))
            phis_t = np.ascontiguousarray(np.swapaxes(phis, 1, 2))
            for i in range(g.size):
                while ptr < n_runs and start[order[ptr]] == g[i]:
                    x[order[ptr]] = x0[order[ptr]]
                    ptr += 1
                hist[i] = x
                x = x @ phis_t[i]
            k_point = table.at(theta)
            for r in range(n_runs):
                lo = max(g0, start[r] + record_from)
                hi = min(g0 + g.size, start[r] + n_steps)
                if lo < hi:
                    h = hist[lo - g0:hi - g0, r]
                    c0 = lo - start[r] - record_from
                    vals[r, c0:c0 + hi - lo] = h @ r0.T + k_point[lo - g0:hi - g0, None] * (h @ r1.T)
        while ptr < n_runs and start[order[ptr]] == g_end:  # runs that start at g_end
            x[order[ptr]] = x0[order[ptr]]
            ptr += 1
        return vals, x

    def _periodic(self, table, omega, dtheta, period, start, x0, n_steps, record_from, r0, r1,
                  block_steps):
        """The periodic path: P = ``period`` steps per revolution, step matrices ``Phi_p``."""
        n_runs = start.size
        phis = self.step_matrices(table, np.arange(period) * dtheta, dtheta, omega)  # [P, 13, 13]
        # 1) first revolution (global steps [0, P)) in lock-step: runs start inside it
        vals, x = self._lockstep(table, omega, dtheta, start, x0, n_steps, record_from, r0, r1,
                                 period, block_steps, phis_of=lambda a, b: phis[a:b])
        g_end = int(start.max()) + n_steps
        n_rev = -(-g_end // period)  # revolutions j = 0 .. n_rev-1 cover [0, n_rev P)
        if n_rev <= 1:
            return vals
        # 2) one-revolution maps from the revolution start: Q_p = Phi_{p-1} ... Phi_0
        q = prefix_products(phis)  # [P + 1, 13, 13], q[P] = one-revolution map M
        # 3) revolution-start states x(jP), j = 1 .. n_rev - 1: x_{j+1} = M x_j
        m_t = q[period].T
        xs = np.empty((n_runs, n_rev - 1, N_STATE + 1))
        xs[:, 0] = x
        for j in range(1, n_rev - 1):
            xs[:, j] = xs[:, j - 1] @ m_t
        # 4) read-outs inside the revolutions: value(jP + p) = (R0 + k_p R1) Q_p x_j
        k_point = table.at(np.arange(period) * dtheta)
        g_rows = (np.einsum("fs,pst->pft", r0, q[:period])
                  + k_point[:, None, None] * np.einsum("fs,pst->pft", r1, q[:period]))
        n_rows = r0.shape[0]
        g_flat = g_rows.reshape(period * n_rows, N_STATE + 1).T  # [13, P * rows]
        chunk = max(1, int(2**22 // (period * n_rows * max(1, n_rev - 1))))  # ~32 MiB blocks
        for c in range(0, n_runs, chunk):
            sel = slice(c, min(c + chunk, n_runs))
            block = (xs[sel].reshape(-1, N_STATE + 1) @ g_flat).reshape(
                xs[sel].shape[0], (n_rev - 1) * period, n_rows)  # global steps [P, n_rev P)
            for i, r in enumerate(range(sel.start, sel.stop)):
                lo = max(period, start[r] + record_from)
                hi = start[r] + n_steps
                if lo < hi:
                    c0 = lo - start[r] - record_from
                    vals[r, c0:c0 + hi - lo] = block[i, lo - period:hi - period]
        return vals


def prefix_products(mats: np.ndarray, block: int | None = None) -> np.ndarray:
    """Prefix products ``Q_0 = I, Q_{p+1} = A_p Q_p`` of a stack ``mats [P, n, n]`` ->
    ``[P + 1, n, n]``, by a blocked scan: prefixes inside ~sqrt(P) blocks for all blocks at once
    (batched matmul), then the block-start products, then one batched product."""
    mats = np.asarray(mats)
    n_p, n = mats.shape[0], mats.shape[-1]
    blk = max(1, int(math.ceil(math.sqrt(n_p)))) if block is None else int(block)
    n_blk = -(-n_p // blk)
    pad = np.broadcast_to(np.eye(n), (n_blk * blk - n_p, n, n))
    a = np.concatenate([mats, pad]).reshape(n_blk, blk, n, n)
    inner = np.empty((n_blk, blk + 1, n, n))
    inner[:, 0] = np.eye(n)
    for i in range(blk):
        inner[:, i + 1] = a[:, i] @ inner[:, i]
    heads = np.empty((n_blk + 1, n, n))
    heads[0] = np.eye(n)
    for b in range(n_blk):
        heads[b + 1] = inner[b, blk] @ heads[b]
    out = (inner[:, :blk] @ heads[:n_blk, None]).reshape(n_blk * blk, n, n)
    return np.concatenate([out[:n_p], heads[n_blk][None]])  # the identity padding leaves Q_P
