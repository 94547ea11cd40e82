"""Six-DOF gearbox dynamics (paper section 3.7): equations of motion and two solvers.

Degrees of freedom ``q = [y1, y2, u1, u2, um, ub]``: vertical (line-of-action) displacement of
pinion and gear (m) and the rotations of pinion, gear, motor and load written **relative to the
nominal rigid rotation** (rad): ``theta1 = Omega t + u1``, ``thetam = Omega t + um``,
``theta2 = (R_b1/R_b2) Omega t + u2``, ``thetab = (R_b1/R_b2) Omega t + ub``.  The change of
variables is exact (the nominal rotation produces neither mesh deflection nor coupling twist) and
keeps the ~1e-7 m mesh deflection from drowning in ``R_b theta`` ~ metres (PHYSICS_FACTS §6.1).

Equations (energy-consistent signs, PHYSICS_FACTS §7.9), with the mesh deflection
``delta = R_b1 u1 - R_b2 u2 - y1 + y2`` and mesh force ``F = k_t(theta1) (delta + mu ddelta/dt)``::

    m1 y1''  + c_r y1' + k_r y1                      = +F
    m2 y2''  + c_r y2' + k_r y2                      = -F
    I1 u1''  + c_c (u1' - um') + k_c (u1 - um)       = -R_b1 F
    I2 u2''  + c_c (u2' - ub') + k_c (u2 - ub)       = +R_b2 F
    Im um''  + c_c (um' - u1') + k_c (um - u1)       = +M1
    Ib ub''  + c_c (ub' - u2') + k_c (ub - u2)       = -M2,      M2 = M1 R_b2 / R_b1

The speed is held by torque balance: with ``M2 = M1 R_b2/R_b1`` the rigid-body mode
``[0, 0, 1, R_b1/R_b2, 1, R_b1/R_b2]`` receives no net torque and no internal force, so its angular
momentum is conserved exactly; starting at the nominal speeds, the mean speeds stay nominal.

The mesh stiffness is looked up at the nominal pinion angle ``phase + Omega t`` (time-varying
mesh stiffness ``k_t(t)``, parametric excitation), which makes the model linear in the state.

* :func:`simulate_reference` - ``scipy.integrate.solve_ivp`` (LSODA/BDF/Radau) at tight
  tolerance, the accuracy reference (optionally with the true angle ``theta1 = Omega t + u1``).
* :class:`FastSolver` - the production path: an exponential (Magnus) integrator whose step
  matrices depend only on time and class, so all runs of a batch share them.  With a whole
  number of steps per revolution the runs advance a revolution at a time with the composed
  one-revolution map and every sample is a linear read-out of the revolution-start states (one
  matrix product for all runs and revolutions); otherwise all runs step together in lock-step.

See ``docs/physics.md``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from .geometry import GearPair

__all__ = [
    "GearboxParams",
    "GearboxModel",
    "StiffnessTable",
    "FastSolver",
    "prefix_products",
    "triangle_average",
    "simulate_reference",
    "quantize_phase",
    "design_antialias_fir",
    "antialias_decimate",
    "ANALYSER_FACTOR",
]

# Analyser convention: usable band = fs / 2.56 (PHYSICS_FACTS §5).
ANALYSER_FACTOR = 2.56
N_DOF = 6
N_STATE = 2 * N_DOF
# A stiffness-table breakpoint is a kink (tooth-pair entry/exit) where its second difference
# exceeds this fraction of k_max.
KINK_REL = 1e-2


@dataclass(frozen=True)
class GearboxParams:
    """Lumped parameters of the 6-DOF model, SI units (PHYSICS_FACTS §1.2).

    Defaults are the **light** damping set (bearing 1.8e3 N s/m, coupling 1 N m s/rad): the
    recalled values 1.8e5 N s/m and 5e5 N m s/rad make the bearings and couplings overdamped
    (zeta ~ 3.6 and ~6e4) and leave a single oscillatory mode; they are selectable as the
    ``physics=recalled`` config.  Mesh damping ``c_t = mesh_damping_s * k_t``.
    """

    mass_pinion_kg: float = 0.96
    mass_gear_kg: float = 2.88
    inertia_pinion_kg_m2: float = 4.3659e-4
    inertia_gear_kg_m2: float = 8.3602e-3
    inertia_motor_kg_m2: float = 0.0021
    inertia_load_kg_m2: float = 0.0105
    bearing_stiffness_n_per_m: float = 6.56e8
    bearing_damping_n_s_per_m: float = 1.8e3
    coupling_stiffness_n_m_per_rad: float = 4.4e4
    coupling_damping_n_m_s_per_rad: float = 1.0
    mesh_damping_s: float = 0.6e-5

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
            ok = ok and math.isfinite(float(value))
            positive = not f.name.endswith(("damping_n_s_per_m", "damping_n_m_s_per_rad", "damping_s"))
            if ok:
                ok = float(value) > 0 if positive else float(value) >= 0
            if not ok:
                want = "a finite number > 0" if positive else "a finite number >= 0"
                raise ValueError(f"physics.{f.name} = {value!r}: expected {want}")

    @classmethod
    def from_mapping(cls, cfg: Mapping) -> GearboxParams:
        """Build from a config mapping; keys that are not parameters (``name``, ``gear``,
        ``stiffness_points_per_rev``, ...) are ignored only if listed in ``ignore``."""
        names = {f.name for f in dataclasses.fields(cls)}
        kwargs = {k: float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v
                  for k, v in cfg.items() if k in names}
        return cls(**kwargs)


class GearboxModel:
    """Matrices of the linear, k_t-dependent model ``M q'' + C(k) q' + K(k) q = f``."""

    def __init__(self, params: GearboxParams | None = None, pair: GearPair | None = None) -> None:
        self.params = GearboxParams() if params is None else params
        self.pair = GearPair() if pair is None else pair
        p = self.params
        self.r_b1_m = float(self.pair.base_radius_pinion_m)
        self.r_b2_m = float(self.pair.base_radius_gear_m)
        self.ratio = self.r_b1_m / self.r_b2_m  # gear speed / pinion speed
        self.mass = np.diag([p.mass_pinion_kg, p.mass_gear_kg, p.inertia_pinion_kg_m2,
                             p.inertia_gear_kg_m2, p.inertia_motor_kg_m2, p.inertia_load_kg_m2])
        kr, cr = p.bearing_stiffness_n_per_m, p.bearing_damping_n_s_per_m
        kc, cc = p.coupling_stiffness_n_m_per_rad, p.coupling_damping_n_m_s_per_rad
        self.k0 = _structure_matrix(kr, kc)
        self.c0 = _structure_matrix(cr, cc)
        # delta = w . q (mesh deflection along the line of action)
        self.w = np.array([-1.0, 1.0, self.r_b1_m, -self.r_b2_m, 0.0, 0.0])
        self.ww = np.outer(self.w, self.w)
        self.rigid_mode = np.array([0.0, 0.0, 1.0, self.ratio, 1.0, self.ratio])
        self._minv = np.diag(1.0 / np.diag(self.mass))

    # -- matrices ------------------------------------------------------------------------------
    def stiffness_matrix(self, k_n_per_m: float) -> np.ndarray:
        return self.k0 + k_n_per_m * self.ww

    def damping_matrix(self, k_n_per_m: float) -> np.ndarray:
        return self.c0 + self.params.mesh_damping_s * k_n_per_m * self.ww

    def force_vector(self, torque_nm: float) -> np.ndarray:
        """Generalised force for motor torque M1 = ``torque_nm`` and balancing load torque M2."""
        return np.array([0.0, 0.0, 0.0, 0.0, torque_nm, -torque_nm / self.ratio])

    def state_matrix(self, k_n_per_m) -> np.ndarray:
        """``A(k)`` of ``x' = A x + b`` for ``x = [q, q']``; ``k`` scalar or array -> [..., 12, 12]."""
        k = np.asarray(k_n_per_m, dtype=float)[..., None, None]
        a = np.zeros(k.shape[:-2] + (N_STATE, N_STATE))
        a[..., :N_DOF, N_DOF:] = np.eye(N_DOF)
        a[..., N_DOF:, :N_DOF] = -self._minv @ (self.k0 + k * self.ww)
        a[..., N_DOF:, N_DOF:] = -self._minv @ (self.c0 + self.params.mesh_damping_s * k * self.ww)
        return a

    def input_vector(self, torque_nm: float = 1.0) -> np.ndarray:
        b = np.zeros(N_STATE)
        b[N_DOF:] = self._minv @ self.force_vector(torque_nm)
        return b

    # -- linear analysis -----------------------------------------------------------------------
    def natural_frequencies_hz(self, k_n_per_m: float) -> np.ndarray:
        """Undamped natural frequencies (Hz, ascending; the first is the rigid-body 0)."""
        lam = scipy.linalg.eigh(self.stiffness_matrix(k_n_per_m), self.mass, eigvals_only=True)
        return np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)

    def eigenvalues(self, k_n_per_m: float) -> np.ndarray:
        """Damped eigenvalues of ``A(k)`` (1/s)."""
        return scipy.linalg.eigvals(self.state_matrix(k_n_per_m))

    def settling_time_s(self, k_n_per_m: float, time_constants: float = 7.0,
                        min_rate_hz: float = 1.0) -> float:
        """``time_constants`` x the slowest decay time 1/|Re lambda| of the modes of A(k).

        The rigid-body pair (lambda = 0) and quasi-static creep modes with |lambda| below
        ``2 pi min_rate_hz`` (the recalled set's coupling creep, -0.088 1/s, which the static
        initial state does not excite) are left out.
        """
        lam = self.eigenvalues(k_n_per_m)
        lam = lam[np.abs(lam) > 2 * np.pi * min_rate_hz]
        rate = float(np.min(np.abs(lam.real)))
        return time_constants / rate

    def static_state(self, k_n_per_m: float, torque_nm: float = 1.0) -> np.ndarray:
        """Static equilibrium ``[q, 0]`` at stiffness ``k`` with the pinion at its nominal angle
        (``u1 = 0``; the rigid-body coordinate is free, the mesh and coupling deflections are not)."""
        if not (math.isfinite(k_n_per_m) and k_n_per_m > 0):
            raise ValueError(f"k_n_per_m = {k_n_per_m!r}: a static equilibrium needs a mesh "
                             f"stiffness > 0 (the mesh carries the torque)")
        kk = self.stiffness_matrix(k_n_per_m)
        e1 = np.zeros(N_DOF)
        e1[2] = 1.0
        aug = np.zeros((N_DOF + 1, N_DOF + 1))
        aug[:N_DOF, :N_DOF] = kk
        aug[:N_DOF, N_DOF] = e1
        aug[N_DOF, :N_DOF] = e1
        rhs = np.concatenate([self.force_vector(torque_nm), [0.0]])
        q = np.linalg.solve(aug, rhs)[:N_DOF]
        return np.concatenate([q, np.zeros(N_DOF)])

    def min_fs_hz(self, k_n_per_m: float) -> float:
        """Lowest output rate that resolves the highest undamped natural frequency at ``k``."""
        return ANALYSER_FACTOR * float(self.natural_frequencies_hz(k_n_per_m)[-1])

    # -- outputs -------------------------------------------------------------------------------
    def pinion_accel(self, x: np.ndarray, k_n_per_m, torque_nm=1.0) -> np.ndarray:
        """``y1''`` (m/s^2) from states ``x [..., 12]`` and the stiffness at the same instants."""
        p = self.params
        q, v = x[..., :N_DOF], x[..., N_DOF:]
        delta = q @ self.w
        ddelta = v @ self.w
        force = np.asarray(k_n_per_m) * (delta + p.mesh_damping_s * ddelta)
        return (force - p.bearing_stiffness_n_per_m * q[..., 0]
                - p.bearing_damping_n_s_per_m * v[..., 0]) / p.mass_pinion_kg


def _structure_matrix(bearing: float, coupling: float) -> np.ndarray:
    m = np.zeros((N_DOF, N_DOF))
    m[0, 0] = m[1, 1] = bearing
    for i, j in ((2, 4), (3, 5)):  # pinion-motor and gear-load couplings
        m[i, i] += coupling
        m[j, j] += coupling
        m[i, j] -= coupling
        m[j, i] -= coupling
    return m


class StiffnessTable:
    """k_t over one pinion revolution as a periodic piecewise-linear function of the angle."""

    def __init__(self, angle_rad: np.ndarray, k_n_per_m: np.ndarray) -> None:
        angle = np.asarray(angle_rad, dtype=float)
        k = np.asarray(k_n_per_m, dtype=float)
        if angle.ndim != 1 or angle.shape != k.shape or angle.size < 2:
            raise ValueError("StiffnessTable: angle_rad and k_n_per_m must be 1-D of equal length >= 2")
        if not (np.all(np.isfinite(k)) and np.all(k >= 0)):
            raise ValueError("StiffnessTable: k_n_per_m must be finite and >= 0")
        if angle[0] != 0.0 or not np.all(np.diff(angle) > 0) or angle[-1] >= 2 * np.pi:
            raise ValueError("StiffnessTable: angle_rad must increase from 0 and stay below 2 pi")
        # Close the table once (np.interp with period= re-sorts on every call, §6 trap).
        self.angle = np.concatenate([angle, [2 * np.pi]])
        self.k = np.concatenate([k, [k[0]]])
        seg = np.diff(self.angle)
        self.cum = np.concatenate([[0.0], np.cumsum(0.5 * (self.k[:-1] + self.k[1:]) * seg)])
        self.total = float(self.cum[-1])  # integral over one revolution (N rad/m)
        self.k_min, self.k_max = float(k.min()), float(k.max())
        self.k_mean = self.total / (2 * np.pi)
        # kinks: breakpoints where the slope changes by more than 1 % of k_max over a cell (the
        # tooth-pair entries and exits; the smooth parts change by ~1e-5 there)
        slope = np.diff(self.k) / seg
        jump = np.abs(slope - np.roll(slope, 1)) * np.minimum(seg, np.roll(seg, 1))
        self.kink_angle = self.angle[:-1][jump > KINK_REL * max(self.k_max, 1e-300)]

    def kinks_in(self, theta0_rad: np.ndarray, dtheta_rad: float) -> np.ndarray:
        """Number of kinks (:attr:`kink_angle`) in each step ``[theta0, theta0 + dtheta]``, ends
        widened by 1e-9 ``dtheta`` so that rounding of ``theta0`` cannot change the count."""
        tol = 1e-9 * dtheta_rad
        a = np.mod(np.asarray(theta0_rad, dtype=float) + tol, 2 * np.pi) - tol
        ext = np.concatenate([self.kink_angle - 2 * np.pi, self.kink_angle,
                              self.kink_angle + 2 * np.pi])
        return (np.searchsorted(ext, a + dtheta_rad + tol, side="right")
                - np.searchsorted(ext, a - tol, side="left"))

    @classmethod
    def from_curve(cls, curve) -> StiffnessTable:
        return cls(curve.angle_rad, curve.k_n_per_m)

    def start_stiffness(self, theta_rad: float) -> float:
        """Stiffness of the static equilibrium a run starts from at pinion angle ``theta_rad``:
        ``k_t(theta)``, or the revolution mean where the mesh carries (almost) no load there
        (``k_t < 1 %`` of the mean: a missing tooth in single contact has no static equilibrium)."""
        k = float(self.at(theta_rad))
        return k if k >= 1e-2 * self.k_mean else self.k_mean

    def at(self, theta_rad) -> np.ndarray:
        """k_t at pinion angles (any real values; wrapped to one revolution)."""
        return np.interp(np.mod(theta_rad, 2 * np.pi), self.angle, self.k)

    def _integral(self, theta: np.ndarray) -> np.ndarray:
        """Exact integral of k from 0 to theta in [0, 2 pi]."""
        i = np.clip(np.searchsorted(self.angle, theta, side="right") - 1, 0, self.angle.size - 2)
        d = theta - self.angle[i]
        width = self.angle[i + 1] - self.angle[i]
        slope = (self.k[i + 1] - self.k[i]) / width
        return self.cum[i] + self.k[i] * d + 0.5 * slope * d * d

    def _integral_unwrapped(self, theta: np.ndarray) -> np.ndarray:
        turns = np.floor(theta / (2 * np.pi))
        return self._integral(theta - turns * 2 * np.pi) + turns * self.total

    def step_stats(self, theta0_rad: np.ndarray, dtheta_rad: float, n_gauss: int = 16):
        """Per step ``[theta0, theta0 + dtheta]``: the mean of k and the Magnus integral
        ``j2 = int (K(s) - K(a)) ds - dtheta (K(b) - K(a)) / 2`` (``K`` = integral of k;
        ``c2 = j2 / Omega^2``), the latter by Gauss-Legendre on the exact ``K``."""
        a = np.mod(np.asarray(theta0_rad, dtype=float), 2 * np.pi)
        ka = self._integral(a)
        kb = self._integral_unwrapped(a + dtheta_rad) - ka
        xg, wg = np.polynomial.legendre.leggauss(n_gauss)
        s = a[..., None] + 0.5 * dtheta_rad * (xg + 1.0)
        quad = 0.5 * dtheta_rad * ((self._integral_unwrapped(s) - ka[..., None]) @ wg)
        return kb / dtheta_rad, quad - 0.5 * dtheta_rad * kb

    def mean_over(self, theta0_rad: np.ndarray, dtheta_rad: float | np.ndarray) -> np.ndarray:
        """Exact mean of k over ``[theta0, theta0 + dtheta]`` (0 < dtheta < 2 pi)."""
        t0 = np.mod(theta0_rad, 2 * np.pi)
        t1 = t0 + dtheta_rad
        wrap = t1 >= 2 * np.pi
        t1 = np.where(wrap, t1 - 2 * np.pi, t1)
        integral = self._integral(t1) - self._integral(t0) + np.where(wrap, self.total, 0.0)
        return integral / dtheta_rad


def quantize_phase(phase_rad, speed_rpm, fs_internal_hz):
    """Round initial pinion angles to whole internal steps (what :class:`FastSolver` uses)."""
    step = 2 * np.pi * np.asarray(speed_rpm, dtype=float) / 60.0 / fs_internal_hz
    return np.round(np.mod(phase_rad, 2 * np.pi) / step) * step


# ------------------------------------------------------------------------------------------
# Reference solver
# ------------------------------------------------------------------------------------------
def simulate_reference(model: GearboxModel, table: StiffnessTable, *, speed_rpm: float,
                       load_nm: float, phase_rad: float, n_samples: int, fs_internal_hz: float,
                       method: str = "LSODA", rtol: float = 1e-9, atol=None, jac: bool = True,
                       angle: str = "nominal", x0: np.ndarray | None = None,
                       return_states: bool = False):
    """Integrate the model with ``solve_ivp`` and sample ``y1''`` at ``n / fs_internal_hz``.

    The model (as in :class:`FastSolver`) looks ``k_t`` up at the nominal pinion angle
    ``phase + Omega t`` (time-varying mesh stiffness k_t(t), the usual parametric excitation);
    ``angle="true"`` uses the true angle ``phase + Omega t + u1`` instead (docs/physics.md reports
    how much that changes).  Starts from the static equilibrium at ``k_t(phase)`` with nominal speeds
    unless ``x0`` is given.  ``atol`` default: 1e-15 m, 1e-13 rad, 1e-11 m/s, 1e-9 rad/s scaled
    to the load.  ``jac=False, rtol=1e-3, atol=1e-6, method="BDF"`` is the naive baseline.
    """
    import scipy.integrate

    if angle not in ("nominal", "true"):
        raise ValueError(f"angle = {angle!r}: expected 'nominal' or 'true'")
    nominal_angle = angle == "nominal"
    omega = 2 * np.pi * speed_rpm / 60.0
    if x0 is None:
        x0 = model.static_state(table.start_stiffness(phase_rad), load_nm)
    b = model.input_vector(load_nm)
    a0 = model.state_matrix(0.0)
    da = model.state_matrix(1.0) - a0  # A(k) = a0 + k da
    u1 = 2

    def kt(t, x):
        theta = phase_rad + omega * t + (0.0 if nominal_angle else x[u1])
        return float(np.interp(theta % (2 * np.pi), table.angle, table.k))

    def rhs(t, x):
        return (a0 + kt(t, x) * da) @ x + b

    def jacobian(t, x):
        return a0 + kt(t, x) * da

    if atol is None:
        s = max(abs(load_nm), 1e-12) / 11.0
        atol = s * np.array([1e-15, 1e-15, 1e-13, 1e-13, 1e-13, 1e-13,
                             1e-11, 1e-11, 1e-9, 1e-9, 1e-9, 1e-9])
    t_eval = np.arange(n_samples) / fs_internal_hz
    kwargs = {"jac": jacobian} if jac and method in ("BDF", "Radau", "LSODA") else {}
    if method in ("LSODA",):
        kwargs["max_step"] = 1.0 / fs_internal_hz  # do not step over tooth-entry ramps
    sol = scipy.integrate.solve_ivp(rhs, (0.0, t_eval[-1]), x0, method=method, t_eval=t_eval,
                                    rtol=rtol, atol=atol, **kwargs)
    if not sol.success:
        raise RuntimeError(f"solve_ivp ({method}) failed: {sol.message}")
    x = sol.y.T
    theta = phase_rad + omega * t_eval + (0.0 if nominal_angle else x[:, u1])
    accel = model.pinion_accel(x, table.at(theta))
    return (accel, x) if return_states else accel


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
                      omega_rad_s: float) -> np.ndarray:
        """Augmented step matrices ``Phi_n`` (``x_{n+1} = Phi_n x_n``) for the steps starting at
        nominal pinion angles ``theta0_rad`` (one step = ``dtheta_rad`` = ``Omega h``).

        A step that contains a kink of k_t (tooth-pair entry or exit, :meth:`StiffnessTable.kinks_in`)
        is the product of ``kink_substeps`` Magnus steps of ``h / kink_substeps``: the Magnus
        truncation error of a step across a kink depends on where in the step the kink falls,
        which differs from tooth to tooth when the mesh period is not a whole number of steps.
        """
        theta0 = np.asarray(theta0_rad, dtype=float)
        kbar, j2 = table.step_stats(theta0, dtheta_rad)
        phis = self.step_matrix(kbar, j2 / omega_rad_s**2)
        s = self.kink_substeps
        if s > 1:
            sel = np.flatnonzero(table.kinks_in(theta0, dtheta_rad) > 0)
            if sel.size:
                sub = self._sub_solver()
                th = theta0[sel][:, None] + (dtheta_rad / s) * np.arange(s)
                kb, jj = table.step_stats(th.ravel(), dtheta_rad / s)
                m = sub.step_matrix(kb, jj / omega_rad_s**2).reshape(sel.size, s, N_STATE + 1,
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
        ``pinion_y`` = ``y1``, ``states`` = the 12 states.  Returns ``R0, R1 [n_rows, 13]`` and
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
            else:
                raise ValueError(f"unknown output {name!r}: expected accel, deflection, "
                                 f"pinion_y or states")
            where[name] = slice(lo, len(r0))
        return np.array(r0), np.array(r1), where

    def simulate(self, table: StiffnessTable, *, speed_rpm: float, load_nm, phase_rad,
                 n_steps: int, record_from: int = 0, outputs=("accel",), method: str = "auto",
                 block_steps: int = 1024, dtype=np.float64) -> dict[str, np.ndarray]:
        """Simulate R runs that share ``table`` and ``speed_rpm`` for ``n_steps`` steps each.

        Each run starts from its static equilibrium at its own initial pinion angle
        ``phase_rad[r]`` (rounded to whole steps, :func:`quantize_phase`) with nominal speeds;
        the response is linear in the torque, so runs are computed for 1 N m and scaled by
        ``load_nm[r]``.  Run r starts at global step ``phase_r / (Omega h)`` so that all runs see
        the same step matrix at every global step.  Returns ``{"accel": [R, n]}`` (``y1''`` in
        m/s^2 at ``t = (record_from + i) h``) and on request ``"deflection"`` (mesh deflection,
        m), ``"pinion_y"`` (``y1``, m) and ``"states"`` ([R, n, 12]), ``n = n_steps - record_from``.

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
            res[name] = (v if name == "states" else v[:, :, 0]).astype(dtype, copy=False)
        return res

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


# ------------------------------------------------------------------------------------------
# Anti-alias decimation
# ------------------------------------------------------------------------------------------
def triangle_average(y: np.ndarray, h_s: float) -> np.ndarray:
    """Triangle-weighted mean of ``y''`` around each inner sample, from samples of ``y``.

    ``(y[n+1] - 2 y[n] + y[n-1]) / h^2 = int tri(t - t_n) y''(t) dt`` exactly, with the triangle
    ``tri(s) = (h - |s|) / h^2`` of width ``2 h`` (a second-order B-spline).  As a pre-filter
    before sampling ``y''`` it has double zeros at every multiple of ``1 / h``, which is where
    the components that fold onto low frequencies sit; its pass-band droop ``sinc^2(f h)`` is
    undone by :func:`design_antialias_fir` with ``triangle=True``.  Returns the ``n - 2`` inner
    samples (last axis).
    """
    y = np.asarray(y, dtype=float)
    return (y[..., 2:] - 2.0 * y[..., 1:-1] + y[..., :-2]) / (h_s * h_s)


def design_antialias_fir(factor: int, pass_frac: float = 1.0 / ANALYSER_FACTOR * 2,
                         atten_db: float = 90.0, triangle: bool = False) -> np.ndarray:
    """Kaiser-window low-pass FIR for decimating by ``factor`` (normalised to the input rate).

    Pass band up to ``pass_frac`` x the output Nyquist frequency (default 2/2.56 = 0.78125: the
    analyser's usable band fs/2.56); stop band from ``fs_out - f_pass``, so nothing that folds
    into the pass band survives with more than ``-atten_db``.  Odd length (linear phase).

    ``triangle=True``: the input is a :func:`triangle_average` (response ``sinc^2(f/fs_in)``);
    the taps are then convolved with the 3-tap symmetric FIR that best undoes ``sinc^2`` over the
    pass band (least squares; residual < 4e-4 at factor 4), so pre-filter x FIR is flat.
    """
    if factor < 1 or int(factor) != factor:
        raise ValueError(f"decimation factor = {factor!r}: expected an integer >= 1")
    factor = int(factor)
    f_pass = pass_frac * 0.5 / factor  # in units of the input rate
    if factor == 1:
        taps = np.array([1.0])
    else:
        f_stop = 1.0 / factor - f_pass
        numtaps, beta = scipy.signal.kaiserord(atten_db, (f_stop - f_pass) * 2.0)
        numtaps |= 1
        taps = scipy.signal.firwin(numtaps, 0.5 * (f_pass + f_stop), window=("kaiser", beta), fs=1.0)
    if triangle:
        f = np.linspace(0.0, f_pass, 512)
        s2 = np.sinc(f) ** 2
        basis = np.stack([np.ones_like(f), 2 * np.cos(2 * np.pi * f)], axis=1) * s2[:, None]
        c0, c1 = np.linalg.lstsq(basis, np.ones_like(f), rcond=None)[0]
        taps = np.convolve(taps, [c1, c0, c1])
    return taps


def antialias_decimate(x: np.ndarray, factor: int, taps: np.ndarray | None = None) -> np.ndarray:
    """Low-pass with :func:`design_antialias_fir` and keep every ``factor``-th sample (zero phase,
    ``scipy.signal.resample_poly``); output sample m is input sample ``factor * m``."""
    taps = design_antialias_fir(factor) if taps is None else taps
    if factor == 1 and taps.size == 1:
        return np.asarray(x) * taps[0]
    return scipy.signal.resample_poly(x, 1, factor, axis=-1, window=taps)
