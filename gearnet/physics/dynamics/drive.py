"""The drive that turns the gearbox: a speed-controlled motor and a constant-torque brake.

A test rig does not run on balanced constant torques: its motor is speed-controlled and its
brake sets the load.  With constant, balanced torques (the paper's model) every loss of the
contact mesh, bearings and couplings is paid from kinetic energy and the gearbox coasts down
(about -0.14 %/s at 1200 rpm and 11 N m); angle-domain processing at the set speed then smears.

``physics.drive`` (:class:`DriveSettings`):

* ``speed_pi`` (default): a speed-controlled DC/servo drive in the classic cascade.  A PI speed
  controller on the motor speed commands the air-gap torque; the inner torque (current) loop
  is a first-order lag of time constant ``T_sigma``; the command is limited to
  ``+-drive_torque_limit_nm`` with conditional integration (no wind-up).  The speed loop is
  tuned by Kessler's symmetric optimum (a = 2) for the drivetrain taken rigid,
  ``J = I_m + I_1 + (I_2 + I_b) (R_b1/R_b2)^2``: crossover ``w_c = 2 pi drive_bandwidth_hz``,
  ``T_sigma = 1 / (a w_c)``, ``K_p = J w_c``, ``K_i = K_p w_c / a`` (integral time
  ``a^2 T_sigma``; 37 deg phase margin).  The brake holds the load torque
  ``M_2 = M_1 R_b2 / R_b1`` (``data.load_nm`` is ``M_1``, the pinion-shaft torque).
* ``constant_torque``: the former model, motor torque ``M_1`` constant (the paper's torque
  balance; the linear mesh conserves the rigid-body momentum exactly and never uses a drive).

Two states join the 12 mechanical ones (:data:`N_STATE_DRIVE` = 14): ``z`` (rad), the integral
of the speed error ``w_ref - w_m = -um'`` (relative coordinates: the set speed is the run's
nominal speed ``Omega``), and ``T_m`` (N m), the motor torque.  A run starts in equilibrium:
``T_m = M_1``, ``K_i z = M_1``.  Run-to-run speed jitter is the set speed of the run, load
jitter the brake torque.  See docs/physics.md ("The drive").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..checks import check_number
from .model import N_DOF, N_STATE, GearboxModel

__all__ = ["DriveSettings", "DriveGains", "DRIVE_KINDS", "N_STATE_DRIVE", "Z", "TM",
           "drive_gains", "rigid_drive_gains", "drive_derivatives", "drive_state_matrix", "drive_initial_states"]

DRIVE_KINDS = ("speed_pi", "constant_torque")
#: Symmetric-optimum ratio: crossover at 1/(a T_sigma), controller zero at w_c / a.
SO_RATIO = 2.0
N_STATE_DRIVE = N_STATE + 2
Z, TM = N_STATE, N_STATE + 1  # indices of the integrator and the motor torque in the state
_WM = N_DOF + 4  # motor speed (relative) in the state


@dataclass(frozen=True)
class DriveSettings:
    """``physics.drive`` (``speed_pi`` | ``constant_torque``), ``physics.drive_bandwidth_hz``
    (speed-loop crossover, Hz; 20 = an industrial DC or vector drive with encoder feedback, far
    below the first torsional mode, 376 Hz) and ``physics.drive_torque_limit_nm`` (210 N m: a drive
    sized for the pair, 1.5 x its 139.2 N m design load, the usual 150 % current limit)."""

    drive: str = "speed_pi"
    drive_bandwidth_hz: float = 20.0
    drive_torque_limit_nm: float = 210.0

    KEYS = ("drive", "drive_bandwidth_hz", "drive_torque_limit_nm")

    def __post_init__(self) -> None:
        if self.drive not in DRIVE_KINDS:
            raise ValueError(f"physics.drive = {self.drive!r}: expected one of {', '.join(DRIVE_KINDS)}")
        check_number("physics", "drive_bandwidth_hz", self.drive_bandwidth_hz, lo=0.0, lo_open=True,
                     hi=1000.0, what=" (Hz, the speed-loop crossover; keep it below the 376 Hz mode)")
        check_number("physics", "drive_torque_limit_nm", self.drive_torque_limit_nm, lo=0.0,
                     lo_open=True, what=" (N m, the motor's torque limit)")

    @classmethod
    def from_mapping(cls, cfg: Mapping) -> DriveSettings:
        """The settings of a ``physics`` mapping: its :attr:`KEYS` (absent or null keys keep the
        defaults; other keys are ignored).

        Raises
        ------
        ValueError
            An unknown drive kind, or a bandwidth or torque limit out of range.

        Examples
        --------
        >>> DriveSettings.from_mapping({"drive": "constant_torque", "drive_bandwidth_hz": None, "mass": 1})
        DriveSettings(drive='constant_torque', drive_bandwidth_hz=20.0, drive_torque_limit_nm=210.0)
        """
        return cls(**{k: cfg[k] for k in cls.KEYS if k in cfg and cfg[k] is not None})


@dataclass(frozen=True)
class DriveGains:
    """The drive as the solvers use it: ``kp`` (N m s/rad), ``ki`` (N m/rad), ``inv_tau``
    (1/s, 0 = torque held), ``limit_nm``, ``integrate`` (1 or 0), ``inertia_kg_m2`` (J)."""

    kind: str
    kp: float
    ki: float
    inv_tau: float
    limit_nm: float
    integrate: float
    inertia_kg_m2: float

    @property
    def tau_s(self) -> float:
        """Time constant of the torque's approach to the controller's demand [s] (``1 / inv_tau``;
        infinite where the torque is held)."""
        return math.inf if self.inv_tau == 0 else 1.0 / self.inv_tau

    def as_array(self) -> np.ndarray:
        """``[kp, ki, inv_tau, limit, integrate]`` (the compiled kernel's drive parameters)."""
        return np.array([self.kp, self.ki, self.inv_tau, self.limit_nm, self.integrate])


def drive_gains(settings: DriveSettings, model: GearboxModel) -> DriveGains:
    """Controller gains of the symmetric optimum for ``model``'s drivetrain (module docstring)."""
    p = model.params
    j = (p.inertia_motor_kg_m2 + p.inertia_pinion_kg_m2
         + (p.inertia_gear_kg_m2 + p.inertia_load_kg_m2) * model.ratio**2)
    return rigid_drive_gains(settings, j)


def rigid_drive_gains(settings: DriveSettings, j: float) -> DriveGains:
    """Controller gains of the symmetric optimum for a drivetrain of rigid inertia ``j``
    [kg m^2] seen at the motor (a gear train's, :mod:`gearnet.physics.train`)."""
    if settings.drive == "constant_torque":
        return DriveGains("constant_torque", 0.0, 0.0, 0.0, math.inf, 0.0, j)
    wc = 2.0 * math.pi * settings.drive_bandwidth_hz
    kp = j * wc
    return DriveGains("speed_pi", kp, kp * wc / SO_RATIO, SO_RATIO * wc,
                      settings.drive_torque_limit_nm, 1.0, j)


def drive_derivatives(g: DriveGains, x: np.ndarray, at: tuple[int, int, int] = (_WM, Z, TM)
                      ) -> tuple[float, float, bool]:
    """``(z', T_m', saturated)`` of state ``x`` (reference implementation of the kernel's);
    ``at``: the indices of the motor speed, the integrator and the motor torque in ``x``."""
    wm, iz, itm = at
    e = -float(x[wm])
    cmd = g.kp * e + g.ki * float(x[iz])
    sat = abs(cmd) > g.limit_nm
    if sat:
        cmd = math.copysign(g.limit_nm, cmd)
    dz = 0.0 if (sat and e * cmd > 0.0) else g.integrate * e  # conditional integration
    return dz, (cmd - float(x[itm])) * g.inv_tau, sat


def drive_initial_states(g: DriveGains, load_nm: float) -> np.ndarray:
    """``[z, T_m]`` of a run in equilibrium at motor torque ``load_nm``."""
    return np.array([load_nm / g.ki if g.ki > 0 else 0.0, float(load_nm)])


def drive_state_matrix(model: GearboxModel, k_n_per_m: float, g: DriveGains) -> np.ndarray:
    """``A`` [14, 14] of the linear model at mesh stiffness ``k`` with the drive (unsaturated):
    for the settling time of the contact model (:func:`settling_time_s`)."""
    a = np.zeros((N_STATE_DRIVE, N_STATE_DRIVE))
    a[:N_STATE, :N_STATE] = model.state_matrix(k_n_per_m)
    minv_m = 1.0 / model.params.inertia_motor_kg_m2
    # the motor torque in the state replaces the constant M1 of the force vector
    a[_WM, TM] = minv_m
    a[Z, _WM] = -g.integrate
    a[TM, _WM] = -g.kp * g.inv_tau
    a[TM, Z] = g.ki * g.inv_tau
    a[TM, TM] = -g.inv_tau
    return a


def settling_time_s(model: GearboxModel, k_n_per_m: float, g: DriveGains,
                    time_constants: float = 7.0, min_rate_hz: float = 1.0) -> float:
    """``time_constants`` x the slowest decay time of the modes of the model with the drive
    (as :meth:`GearboxModel.settling_time_s`: the rigid-body pair and creep below
    ``2 pi min_rate_hz`` left out)."""
    lam = np.linalg.eigvals(drive_state_matrix(model, k_n_per_m, g))
    lam = lam[np.abs(lam) > 2 * np.pi * min_rate_hz]
    return time_constants / float(np.min(np.abs(lam.real)))
