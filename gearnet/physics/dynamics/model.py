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
* :class:`~gearnet.physics.dynamics.fast.FastSolver` - the production path (its own module): an exponential (Magnus)
  integrator whose step matrices depend only on time and class, so all runs of a batch share them.  With a whole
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

from ..mesh.geometry import GearPair
from ..sensing.acquisition import ANALYSER_FACTOR

__all__ = [
    "GearboxParams",
    "GearboxModel",
    "StiffnessTable",
    "simulate_reference",
    "quantize_phase",
]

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
        """``K(k) = K0 + k w w^T`` ``[6, 6]`` for mesh stiffness ``k_n_per_m`` [N/m]."""
        return self.k0 + k_n_per_m * self.ww

    def damping_matrix(self, k_n_per_m: float) -> np.ndarray:
        """``C(k) = C0 + mu k w w^T`` ``[6, 6]`` (``mu = mesh_damping_s`` [s]) at mesh stiffness
        ``k_n_per_m`` [N/m]."""
        return self.c0 + self.params.mesh_damping_s * k_n_per_m * self.ww

    def force_vector(self, load_nm: float) -> np.ndarray:
        """Generalised force for motor torque M1 = ``load_nm`` and balancing load torque M2."""
        return np.array([0.0, 0.0, 0.0, 0.0, load_nm, -load_nm / self.ratio])

    def state_matrix(self, k_n_per_m) -> np.ndarray:
        """``A(k)`` of ``x' = A x + b`` for ``x = [q, q']``; ``k`` scalar or array -> [..., 12, 12]."""
        k = np.asarray(k_n_per_m, dtype=float)[..., None, None]
        a = np.zeros(k.shape[:-2] + (N_STATE, N_STATE))
        a[..., :N_DOF, N_DOF:] = np.eye(N_DOF)
        a[..., N_DOF:, :N_DOF] = -self._minv @ (self.k0 + k * self.ww)
        a[..., N_DOF:, N_DOF:] = -self._minv @ (self.c0 + self.params.mesh_damping_s * k * self.ww)
        return a

    def input_vector(self, load_nm: float = 1.0) -> np.ndarray:
        """``b [12]`` of ``x' = A x + b``: 0 for the displacements, ``M^-1 f`` for the velocities,
        ``f`` the generalised force of :meth:`force_vector` at torque ``load_nm`` [N m]."""
        b = np.zeros(N_STATE)
        b[N_DOF:] = self._minv @ self.force_vector(load_nm)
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

    def static_state(self, k_n_per_m: float, load_nm: float = 1.0) -> np.ndarray:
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
        rhs = np.concatenate([self.force_vector(load_nm), [0.0]])
        q = np.linalg.solve(aug, rhs)[:N_DOF]
        return np.concatenate([q, np.zeros(N_DOF)])

    def min_fs_hz(self, k_n_per_m: float) -> float:
        """Lowest output rate that resolves the highest undamped natural frequency at ``k``."""
        return ANALYSER_FACTOR * float(self.natural_frequencies_hz(k_n_per_m)[-1])

    # -- outputs -------------------------------------------------------------------------------
    def pinion_accel(self, x: np.ndarray, k_n_per_m, load_nm=1.0) -> np.ndarray:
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
        """The table of a mesh-stiffness curve (``angle_rad`` [rad], ``k_n_per_m`` [N/m]), e.g.
        :func:`gearnet.physics.mesh.stiffness.mesh_stiffness`'s result."""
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
