"""One-way, pair-by-pair tooth contact at the true angles (the default ``physics.mesh=contact``).

Every pinion tooth j forms a pair with the gear tooth it meets.  With the true angles
``theta1 = phase + Omega t + u1`` (pinion) and ``theta_g = phase + Omega t + u2 / ratio`` (gear,
in pinion-angle units) the pair's rotation since its nominal start is ``psi1_j = theta1 - j p``
(pinion side) and ``psig_j = theta_g - j p`` (gear side), ``p = 2 pi / z1``.  The penetration
along the line of action is::

    d_j = delta - gp_j(psi1_j) - gg(psig_j) - e(theta1, theta2),
    delta = R_b1 u1 - R_b2 u2 - y1 + y2

* ``gp_j`` (pinion side): 0 inside the nominal zone, the sharp-corner gap of the pinion tip corner
  against the gear flank after the end of the zone (CONTACT_FACTS section 1), plus the pinion
  tip relief; a tooth broken from the tip ends its zone at the reduced tip circle and keeps the
  relief below its break line.
* ``gg`` (gear side): the gap of the gear tip corner against the pinion flank before the start,
  plus the gear tip relief.  Writing each gap as a function of the angle of the member that owns
  the corner gives the lever arms of CONTACT_FACTS section 1: the struck member keeps ``R_b``,
  the corner owner's arm shrinks (``R_b1 - gp'`` on the pinion, ``R_b2 + gg' / ratio`` on the gear).
* ``e`` (eccentricity/runout): ``e1 sin(theta1 + phi1) + e2 sin(theta2 + phi2)``.
* Manufacturing deviations (:mod:`gearnet.physics.mesh.deviations`, one physical gear set per table
  set): each pinion tooth j and each gear tooth k adds its position (cumulative pitch), profile
  slope and profile form deviation to its own gap row.  Pair j meets gear tooth
  ``(J + gear_offset) mod z2``, ``J`` the unwrapped mesh count (``psi1_j = theta1 - J p``) and
  ``gear_offset`` the run's gear tooth at mesh 0 (19 and 48 are coprime: every pinion tooth
  meets every gear tooth once in 912 meshes).
* Faults as geometry: a worn tooth's gap grows by the wear depth at the contact point
  (``SurfaceWear.wear_at_roll``); a chip or pits take contact width from the pair, whose lost
  share carries no load (``tooth_pair_stiffness(loaded_width=True)``).

Pair force ``F_j = max(0, k_j d_j + c_j d_j')`` while ``d_j > 0`` (never tensile), with
``k_j(psi1_j)`` the potential-energy single-pair stiffness (frozen at its boundary values outside
the nominal zone) and ``c_j = mesh_damping_s k_j``.  The generalised forces are those of the
strain energy ``U = 1/2 sum k_j d_j^2`` (Lagrange) plus the damping part ``(F_j - k_j d_j)``
along ``grad d_j``, so the energy balance holds exactly (tests/test_contact.py).  The back flank
touches across the backlash ``b`` when ``delta - e < -b`` (dead zone, Kahraman & Singh 1990),
with the mean pair stiffness.  The motor torque is a state of the drive
(:mod:`gearnet.physics.dynamics.drive`: a speed-controlled motor against a constant-torque brake; the state
has 14 entries).  See docs/physics.md.

:class:`ContactSettings` (validated settings), :func:`contact_tables` (per-tooth tables of ``k``, ``gp``,
``gg``), :class:`ContactModel` (the Python right-hand side, the reference; the independent static solution;
energies), :func:`simulate_contact_reference` (``solve_ivp``); :mod:`gearnet.physics.contact.fast`: the fast path.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..checks import check_number
from ..dynamics.drive import (
    N_STATE_DRIVE,
    TM,
    DriveGains,
    DriveSettings,
    drive_derivatives,
    drive_gains,
    drive_initial_states,
)
from ..dynamics.model import N_DOF, N_STATE, GearboxModel
from ..mesh.deviations import UnitDeviations, iso1328_tolerances
from ..mesh.faults import BrokenTooth, Fault, Healthy
from ..mesh.geometry import GearPair
from ..mesh.stiffness import tooth_pair_stiffness
from .geometry import corner_gaps_m
from .splines import spline_coefficients, spline_value

__all__ = ["ContactSettings", "ContactTables", "ContactModel", "PairKinematics", "EnergyTerms", "contact_tables",
           "with_deviations", "corner_gaps_m", "simulate_contact_reference", "iso1328_runout_um", "RELIEF_KINDS",
           "GAP_CAP_M", "MESH_KINDS"]

RELIEF_KINDS = ("none", "linear", "parabolic")
GAP_CAP_M = 1e-3  #: gaps beyond any deflection are capped here [m] (tables stay finite and smooth)
MESH_KINDS = ("contact", "linear")


def _finite(key: str, value, lo: float | None = None, lo_open: bool = False, hi: float | None = None, what: str = ""):
    return check_number("physics", key, value, lo=lo, lo_open=lo_open, hi=hi, what=what)


@dataclass(frozen=True)
class ContactSettings:
    """Contact-model settings (the ``physics`` keys of the same names).

    ``backlash_um``: normal backlash j_bn (µm, >= 0); default 140 µm, the ISO/TR 10064-2 minimum
    ``(2/3)(0.06 + 0.0005 a + 0.03 m)`` mm for the 19/48 pair.  ``tip_relief_kind`` (``none``,
    ``linear``, ``parabolic``), ``tip_relief_um`` (amount at the tip, µm, >= 0) and
    ``tip_relief_length`` (fraction of the active profile, in (0, 1]) apply to the tips of both
    members; the default is long linear relief of 16.65 µm over 0.3923 of the profile: the
    single-pair deflection at the 139.2 N m design load (8.10 µm) plus the grade-6 base pitch
    deviation (8.55 µm), :mod:`gearnet.physics.contact.relief`.
    ``contact_substeps``: Dormand-Prince steps of the fast path per internal sample (default 1:
    below 3e-4 relative RMS error against the reference for every class).  ``table_points``:
    samples of each pair table over ``[-extension_deg, Psi + extension_deg]``; 1024 (0.041 deg)
    changes the output by 4e-4 relative RMS against 4096, whereas finer tables make the fixed-step
    fast path less accurate (the splines' third derivative jumps at every knot; docs/physics.md).
    """

    mesh: str = "contact"
    backlash_um: float = 140.0
    tip_relief_kind: str = "linear"
    tip_relief_um: float = 16.65
    tip_relief_length: float = 0.3923
    contact_substeps: int = 1
    extension_deg: float = 6.0
    table_points: int = 1024

    KEYS = ("mesh", "backlash_um", "tip_relief_kind", "tip_relief_um", "tip_relief_length",
            "contact_substeps", "extension_deg", "table_points")

    def __post_init__(self) -> None:
        if self.mesh not in MESH_KINDS:
            raise ValueError(f"physics.mesh = {self.mesh!r}: expected one of {', '.join(MESH_KINDS)}")
        _finite("backlash_um", self.backlash_um, lo=0.0, what=" (µm, the normal backlash)")
        if self.tip_relief_kind not in RELIEF_KINDS:
            raise ValueError(f"physics.tip_relief_kind = {self.tip_relief_kind!r}: expected one of "
                             f"{', '.join(RELIEF_KINDS)}")
        _finite("tip_relief_um", self.tip_relief_um, lo=0.0, what=" (µm of material removed at the tip)")
        _finite("tip_relief_length", self.tip_relief_length, lo=0.0, lo_open=True, hi=1.0,
                what=" (fraction of the active profile; longer than the profile is impossible)")
        for key in ("contact_substeps", "table_points"):
            v = getattr(self, key)
            low = 1 if key == "contact_substeps" else 64
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ValueError(f"physics.{key} = {v!r}: expected an integer >= {low}")
        _finite("extension_deg", self.extension_deg, lo=0.5, hi=9.0)

    @classmethod
    def from_mapping(cls, cfg: Mapping) -> ContactSettings:
        """The settings of a ``physics`` mapping: its :attr:`KEYS` (absent or null keys keep the
        defaults; other keys are ignored).  Raises ``ValueError`` for a value out of range."""
        kw = {k: cfg[k] for k in cls.KEYS if k in cfg and cfg[k] is not None}
        return cls(**kw)

    @property
    def relief_m(self) -> float:
        """Tip relief at the tip [m]: ``tip_relief_um * 1e-6``, 0 for ``tip_relief_kind="none"``."""
        return 0.0 if self.tip_relief_kind == "none" else self.tip_relief_um * 1e-6


def iso1328_runout_um(module_m: float, diameter_m: float, grade: int) -> float:
    """Radial runout tolerance F_r (µm) of ISO 1328-2:1997 Annex B: ``F_r = 0.8 F_p`` with
    ``F_p = 0.3 m + 1.25 sqrt(d) + 7`` at grade 5 (m, d in mm, geometric means of the standard
    intervals), times sqrt(2) per grade (CONTACT_FACTS section 5;
    :func:`gearnet.physics.mesh.deviations.iso1328_tolerances`)."""
    return iso1328_tolerances(module_m, diameter_m, grade).runout_um


# ------------------------------------------------------------------------------------------
# Pair tables
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ContactTables:
    """Tables over the pair angle ``psi = psi0 + i dpsi``, i < n (rad).

    ``k [rows, n]`` pair stiffness (N/m) and ``gp [rows, n]`` pinion-side gap (m) of each distinct
    tooth, ``row_of_tooth [z1]`` which row each pinion tooth uses, ``gg [grows, n]`` the gear-side
    gap of each distinct gear tooth (one row on perfect gears), ``row_of_gear_tooth [z2]`` which
    row each gear tooth uses, ``k_back`` the back-flank stiffness (N/m), ``backlash_m``.
    """

    psi0: float
    dpsi: float
    k: np.ndarray
    gp: np.ndarray
    gg: np.ndarray
    row_of_tooth: np.ndarray
    k_back: float
    backlash_m: float
    span_rad: float
    z1: int
    row_of_gear_tooth: np.ndarray | None = None  # None: every gear tooth on row 0
    kc: np.ndarray | None = None  # C2 cubic-spline coefficients [rows, n-1, 4] of k, gp, gg (None: computed)
    gpc: np.ndarray | None = None
    ggc: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.gg.ndim == 1:
            object.__setattr__(self, "gg", self.gg[None, :])
        if self.row_of_gear_tooth is None:
            object.__setattr__(self, "row_of_gear_tooth", np.zeros(1, dtype=np.int64))
        for name, src in (("kc", self.k), ("gpc", self.gp), ("ggc", self.gg)):
            if getattr(self, name) is None:
                object.__setattr__(self, name, spline_coefficients(src, self.dpsi))

    @property
    def z2(self) -> int:
        """Gear teeth the gear-side rows tell apart (1 where all are alike)."""
        return int(self.row_of_gear_tooth.size)

    @property
    def psi(self) -> np.ndarray:
        """The table's pair angles ``psi0 + i dpsi`` [rad], ``[n]``."""
        return self.psi0 + self.dpsi * np.arange(self.k.shape[1])

    @property
    def psi_end(self) -> float:
        """The table's last pair angle [rad]."""
        return self.psi0 + self.dpsi * (self.k.shape[1] - 1)


def _relief_profile(x: np.ndarray, amount: float, length: float, kind: str) -> np.ndarray:
    """Relief (m) at distance ``x`` into the relieved band (>= 0), ``length`` the band length."""
    if kind == "none" or amount == 0.0:
        return np.zeros_like(x)
    u = np.clip(x / length, 0.0, None)
    return amount * (u if kind == "linear" else u * u)


def contact_tables(fault: Fault, pair: GearPair, settings: ContactSettings,
                   deviations: UnitDeviations | None = None) -> ContactTables:
    """Pair stiffness and gap tables of a class (the fault changes only its own tooth's pairs;
    wear changes every pinion tooth) on one physical gear set: ``deviations`` adds each pinion
    and gear tooth's manufacturing deviation to its own row (None or perfect: one row per
    distinct tooth, as for ideal gears)."""
    span = pair.engagement_span_rad
    ext = math.radians(settings.extension_deg)
    n = int(settings.table_points)
    psi = np.linspace(-ext, span + ext, n)
    dpsi = float(psi[1] - psi[0])
    relief, kind = settings.relief_m, settings.tip_relief_kind
    length = settings.tip_relief_length * span

    # gear side (healthy gear teeth): corner gap before the start + gear tip relief
    before = np.clip(-psi, 0.0, None)
    g_b, _ = corner_gaps_m(pair, before, np.zeros_like(psi))
    g_b = np.minimum(np.maximum.accumulate(np.where(psi < 0.0, g_b, 0.0)[::-1])[::-1], GAP_CAP_M)
    gg = g_b + _relief_profile(length - psi, relief, length, kind)

    def rows_for(tooth: Fault):
        end_roll = pair.roll_end_rad
        full_tip = True
        if isinstance(tooth, BrokenTooth):
            end_roll = tooth.contact_end_roll_rad(pair)
            full_tip = tooth.height_loss_m(pair) == 0.0
            if tooth.missing or not math.isfinite(end_roll):
                return np.zeros(n), np.full(n, GAP_CAP_M)
        psi_end = end_roll - pair.roll_start_rad
        roll = pair.roll_start_rad + np.clip(psi, 0.0, psi_end)
        wear = tooth.wear_at_roll(pair, roll)  # 0 but for wear (its depth along the profile)
        # a chip or pits: the lost contact width carries no load (loaded_width); wear: the
        # flank lies back by its depth at the contact point
        k = tooth_pair_stiffness(tooth, pair, roll, loaded_width=True).k_pair
        ra = pair.base_radius_pinion_m * math.sqrt(1.0 + end_roll**2)
        _, g_a = corner_gaps_m(pair, np.zeros_like(psi), np.clip(psi - psi_end, 0.0, None),
                               tip_radius_pinion_m=ra)
        # far past the end the corner formula leaves its domain; the gap is beyond any
        # deflection there (> 1 mm): keep it monotone and cap it at 1 mm
        gp = np.minimum(np.maximum.accumulate(np.where(psi > psi_end, g_a, 0.0)), GAP_CAP_M) + wear
        # the relief is the healthy profile's (band measured from the full tip, psi_tip): a tooth
        # broken from the tip keeps it below the break line, and its sharp break corner sits
        # on the relieved flank (the relief at the break line, held past the shortened zone)
        psi_tip = pair.roll_end_rad - pair.roll_start_rad
        at = psi if full_tip else np.minimum(psi, psi_end)
        return k, gp + _relief_profile(at - (psi_tip - length), relief, length, kind)

    healthy = rows_for(Healthy())
    z1 = pair.teeth_pinion
    if isinstance(fault, Healthy) and type(fault) is Healthy:
        k, gp, row = healthy[0][None], healthy[1][None], np.zeros(z1, dtype=np.int64)
    elif fault.all_teeth:
        kf, gpf = rows_for(fault)
        k, gp, row = kf[None], gpf[None], np.zeros(z1, dtype=np.int64)
    else:
        kf, gpf = rows_for(fault)
        k, gp = np.stack([healthy[0], kf]), np.stack([healthy[1], gpf])
        row = np.zeros(z1, dtype=np.int64)
        row[0] = 1
    k_back = float(np.mean(healthy[0][(psi >= 0) & (psi <= span)])) * pair.contact_ratio
    # a tooth that never touches: stiffness 0 and the capped gap
    gp = np.where(np.isfinite(gp), gp, GAP_CAP_M)
    tables = ContactTables(float(psi[0]), dpsi, np.ascontiguousarray(k), np.ascontiguousarray(gp),
                           np.ascontiguousarray(gg), row, k_back, settings.backlash_um * 1e-6, span, z1)
    return tables if deviations is None else with_deviations(tables, deviations)


def with_deviations(tables: ContactTables, deviations: UnitDeviations) -> ContactTables:
    """The tables of one physical gear set: every pinion and gear tooth its own row, its class row
    plus its manufacturing deviation along the active profile (pinion: 0 at the start of contact,
    1 at its tip; gear: 1 at its tip, where contact starts; the profile's end values hold beyond
    it).  Perfect gears: the tables as they are."""
    tb = tables
    if deviations.is_perfect:
        return tb
    z2 = deviations.gear.teeth
    if deviations.pinion.teeth != tb.z1 or tb.z2 != 1:
        raise ValueError(f"deviations of a {deviations.pinion.teeth}/{z2} pair for tables of "
                         f"{tb.z1} pinion teeth and {tb.z2} gear rows: expected the tables of perfect "
                         f"gears of the same pair")
    x = np.clip(tb.psi / tb.span_rad, 0.0, 1.0)
    gp = tb.gp[tb.row_of_tooth]
    gp = np.where(gp >= GAP_CAP_M, GAP_CAP_M, gp + deviations.pinion.gap_m(x))  # never touches: stays
    gg = tb.gg[0][None, :] + deviations.gear.gap_m(1.0 - x)
    return ContactTables(tb.psi0, tb.dpsi, np.ascontiguousarray(tb.k[tb.row_of_tooth]),
                         np.ascontiguousarray(gp), np.ascontiguousarray(gg),
                         np.arange(tb.z1, dtype=np.int64), tb.k_back, tb.backlash_m, tb.span_rad,
                         tb.z1, np.arange(z2, dtype=np.int64))


# ------------------------------------------------------------------------------------------
# The model (Python reference implementation)
# ------------------------------------------------------------------------------------------
class PairKinematics(NamedTuple):
    """The state of every pinion tooth's pair at one instant (:meth:`ContactModel.pairs`); arrays
    of one entry per pinion tooth ``j`` unless noted."""

    d: np.ndarray
    """Penetration along the line of action [m]; ``-inf`` for a tooth outside the tables."""
    dd: np.ndarray
    """Rate of the penetration [m/s]."""
    k: np.ndarray
    """Pair stiffness [N/m]."""
    dk: np.ndarray
    """Derivative of the pair stiffness along the pair angle [N/(m rad)]."""
    arm1: np.ndarray
    """``d(d)/d(u1)``: the pinion-side lever arm [m]."""
    arm2: np.ndarray
    """``d(d)/d(u2)``: the gear-side lever arm [m] (negative)."""
    psi1: np.ndarray
    """Pair angle since the nominal start, pinion side [rad]."""
    delta_e: float
    """Mesh deflection less the runout term, ``delta - e`` [m] (scalar: the back flank's)."""
    ddelta: float
    """Rate of the mesh deflection [m/s] (scalar)."""
    gear_tooth: np.ndarray
    """The gear tooth each pinion tooth meets (integers)."""


class EnergyTerms(NamedTuple):
    """Mechanical energy and powers at one instant (:meth:`ContactModel.energy_terms`)."""

    energy: float
    """Kinetic plus strain energy, absolute speeds [J]."""
    p_in: float
    """Power put in by the motor and the brake [W]."""
    p_diss: float
    """Power dissipated by bearings, couplings and mesh [W]."""
    p_mesh_diss: float
    """The mesh's share of ``p_diss`` [W]."""


class ContactModel:
    """The 6-DOF gearbox with one-way pair contact; the Python (reference) implementation.

    The arguments its methods share: ``t`` (time, s), ``x`` (the state, 14 entries: the 12
    mechanical ones, then the drive's integrator and motor torque, :mod:`gearnet.physics.dynamics.drive`),
    ``omega`` (the set pinion speed, rad/s), ``load_nm`` (M1, the pinion-shaft load torque, N m:
    the brake holds ``M1 R_b2 / R_b1``), ``phase`` (initial pinion angle, rad; 0 = tooth 0 at its
    nominal start), ``ecc`` = (e1 m, phi1 rad, e2 m, phi2 rad), ``gear_offset`` (the gear tooth
    that meets pinion tooth 0 at mesh 0; it matters only where the gear teeth differ, i.e. with
    manufacturing deviations).  ``drive``: settings or gains, default the speed-controlled drive.
    :func:`simulate_contact_reference` integrates it.
    """

    def __init__(self, model: GearboxModel, tables: ContactTables,
                 drive: DriveSettings | DriveGains | None = None) -> None:
        self.model = model
        self.tables = tables
        drive = DriveSettings() if drive is None else drive
        self.drive = drive if isinstance(drive, DriveGains) else drive_gains(drive, model)
        p = model.params
        self.rb1, self.rb2, self.ratio = model.r_b1_m, model.r_b2_m, model.ratio
        self.pitch = 2.0 * math.pi / tables.z1
        self.z2 = int(model.pair.teeth_gear)
        self.mu = p.mesh_damping_s
        self.minv = 1.0 / np.diag(model.mass)

    # -- pair kinematics -----------------------------------------------------------------------
    def pairs(self, t: float, x: np.ndarray, omega: float, phase: float, ecc=(0.0, 0.0, 0.0, 0.0),
              gear_offset: int = 0) -> PairKinematics:
        """Per pinion tooth j: penetration d, its rate, stiffness k, dk/dpsi and the gradient of
        d along (u1, u2); entries of teeth outside the table are d = -inf.  ``gear_tooth``: the
        gear tooth each pinion tooth meets, ``(J + gear_offset) mod z2`` with ``J`` the unwrapped
        mesh count of the pair."""
        tb = self.tables
        q, v = x[:N_DOF], x[N_DOF:N_STATE]
        th1 = phase + omega * t + q[2]
        thg = phase + omega * t + q[3] / self.ratio
        th2 = self.ratio * (phase + omega * t) + q[3]
        j = np.arange(tb.z1)
        psi1 = np.mod(th1 - j * self.pitch - tb.psi0, 2 * math.pi) + tb.psi0
        psig = psi1 + (thg - th1)
        inside = (psi1 < tb.psi_end) & (psig < tb.psi_end) & (psig > tb.psi0)
        rows = tb.row_of_tooth
        k, dk = spline_value(tb.kc, rows, tb.psi0, tb.dpsi, psi1)
        gp, dgp = spline_value(tb.gpc, rows, tb.psi0, tb.dpsi, psi1)
        mesh = np.rint((th1 - psi1) / self.pitch).astype(np.int64)  # J: psi1 = theta1 - J p
        gear_tooth = np.mod(mesh + int(gear_offset), self.z2)
        gg, dgg = spline_value(tb.ggc, tb.row_of_gear_tooth[np.mod(gear_tooth, tb.z2)], tb.psi0,
                          tb.dpsi, psig)
        e1, p1, e2, p2 = ecc
        ecc_d = e1 * math.sin(th1 + p1) + e2 * math.sin(th2 + p2)
        de1, de2 = e1 * math.cos(th1 + p1), e2 * math.cos(th2 + p2)
        delta = self.rb1 * q[2] - self.rb2 * q[3] - q[0] + q[1]
        ddelta = self.rb1 * v[2] - self.rb2 * v[3] - v[0] + v[1]
        w1 = omega + v[2]
        wg = omega + v[3] / self.ratio
        d = delta - gp - gg - ecc_d
        dd = ddelta - dgp * w1 - dgg * wg - de1 * w1 - de2 * (self.ratio * omega + v[3])
        d = np.where(inside, d, -np.inf)
        arm1 = self.rb1 - dgp - de1  # d(d)/d(u1)
        arm2 = -self.rb2 - dgg / self.ratio - de2  # d(d)/d(u2)
        return PairKinematics(d=d, dd=dd, k=k, dk=dk, arm1=arm1, arm2=arm2, psi1=psi1,
                              delta_e=delta - ecc_d, ddelta=ddelta, gear_tooth=gear_tooth)

    def pair_forces(self, t, x, omega, phase, ecc=(0.0, 0.0, 0.0, 0.0), gear_offset: int = 0):
        """``F_j`` (N, >= 0) of every pinion tooth's pair and the back-flank force (N, >= 0)."""
        pr = self.pairs(t, x, omega, phase, ecc, gear_offset)
        pos = pr.d > 0
        f = np.where(pos, pr.k * np.where(pos, pr.d, 0.0) + self.mu * pr.k * pr.dd, 0.0)
        f = np.maximum(f, 0.0)
        tb = self.tables
        db = -pr.delta_e - tb.backlash_m
        return f, max(0.0, tb.k_back * db - self.mu * tb.k_back * pr.ddelta) if db > 0 else 0.0, pr

    def generalized_force(self, t, x, omega, load_nm, phase, ecc=(0.0, 0.0, 0.0, 0.0),
                          gear_offset: int = 0):
        """``(gen [6], F [z1], F_back)``: generalised forces on ``q`` (couplings, bearings, the brake's
        and the motor's torques, pair and back-flank contact; N, N m) and the pair and back-flank
        forces [N] (:meth:`pair_forces`).  Arguments as in the class docstring."""
        m = self.model
        q, v = x[:N_DOF], x[N_DOF:N_STATE]
        mesh, f, fb = self.mesh_forces(t, x, omega, phase, ecc, gear_offset)
        load = m.force_vector(load_nm)  # the brake's torque on the load shaft
        load[4] = x[TM]  # the motor's torque: a state of the drive
        gen = -(m.k0 @ q) - (m.c0 @ v) + load
        gen[:4] += mesh
        return gen, f, fb

    def mesh_forces(self, t, x, omega, phase, ecc=(0.0, 0.0, 0.0, 0.0), gear_offset: int = 0):
        """``(g [4], F [z1], F_back)``: the mesh's own generalised forces on ``(y1, y2, u1, u2)``
        (pair and back-flank contact, N and N m; what :meth:`generalized_force` adds to the
        structure's, and a gear train adds per mesh) and the forces of :meth:`pair_forces`."""
        f, fb, pr = self.pair_forces(t, x, omega, phase, ecc, gear_offset)
        dsafe = np.where(pr.d > 0, pr.d, 0.0)
        ftot = float(np.sum(f))
        g = np.array([ftot - fb, -(ftot - fb),
                      fb * self.rb1 - float(np.sum(f * pr.arm1 + 0.5 * pr.dk * dsafe**2)),
                      -(float(np.sum(f * pr.arm2)) + fb * self.rb2)])
        return g, f, fb

    def rhs(self, t, x, omega, load_nm, phase, ecc=(0.0, 0.0, 0.0, 0.0), gear_offset: int = 0):
        """``dx/dt [14]`` (what ``solve_ivp`` integrates): the velocities, ``M^-1`` times
        :meth:`generalized_force`, then the drive's integrator and motor-torque rates."""
        gen, _, _ = self.generalized_force(t, x, omega, load_nm, phase, ecc, gear_offset)
        dz, dtm, _ = drive_derivatives(self.drive, x)
        return np.concatenate([x[N_DOF:N_STATE], gen * self.minv, [dz, dtm]])

    def pinion_accel(self, t, x, omega, load_nm, phase, ecc=(0.0, 0.0, 0.0, 0.0),
                     gear_offset: int = 0) -> float:
        """The pinion's line-of-action acceleration ``y1''`` [m/s^2] (what the sensor measures)."""
        gen, _, _ = self.generalized_force(t, x, omega, load_nm, phase, ecc, gear_offset)
        return float(gen[0] * self.minv[0])

    # -- energies ------------------------------------------------------------------------------
    def energy_terms(self, t, x, omega, load_nm, phase, ecc=(0.0, 0.0, 0.0, 0.0),
                     gear_offset: int = 0) -> EnergyTerms:
        """Mechanical energy (J, absolute speeds), and the powers (W): input by the motor (its
        torque is the drive's state) and the brake, dissipated by bearings, couplings and mesh."""
        m = self.model
        q, v = x[:N_DOF], x[N_DOF:N_STATE]
        speeds = np.array([0.0, 0.0, omega, self.ratio * omega, omega, self.ratio * omega]) + v
        kin = 0.5 * float(np.sum(np.diag(m.mass) * speeds**2))
        f, fb, pr = self.pair_forces(t, x, omega, phase, ecc, gear_offset)
        pos = pr.d > 0
        dsafe = np.where(pos, pr.d, 0.0)
        u_mesh = 0.5 * float(np.sum(np.where(pos, pr.k * dsafe**2, 0.0)))
        tb = self.tables
        db = -pr.delta_e - tb.backlash_m
        u_back = 0.5 * tb.k_back * db * db if db > 0 else 0.0
        u_struct = 0.5 * float(q @ m.k0 @ q)
        p_in = float(x[TM]) * speeds[4] - load_nm / self.ratio * speeds[5]
        p_struct = float(v @ m.c0 @ v)
        damp = np.where(pos, f - pr.k * dsafe, 0.0)
        p_mesh = float(np.sum(damp * pr.dd))
        if db > 0:
            p_mesh += (fb - tb.k_back * db) * (-pr.ddelta)
        return EnergyTerms(energy=kin + u_mesh + u_back + u_struct, p_in=p_in,
                           p_diss=p_struct + p_mesh, p_mesh_diss=p_mesh)

    # -- statics -------------------------------------------------------------------------------
    def static_deflection(self, theta1_rad: float, load_nm: float, gear_offset: int = 0,
                          ecc=(0.0, 0.0, 0.0, 0.0)) -> float:
        """Mesh deflection ``delta`` (m) of the static equilibrium with the pinion at ``theta1``
        (:meth:`static_pairs` gives its pairs)."""
        return self._static_solution(theta1_rad, load_nm, gear_offset, ecc)[0]

    def static_pairs(self, theta1_rad: float, load_nm: float, gear_offset: int = 0,
                     ecc=(0.0, 0.0, 0.0, 0.0)) -> PairKinematics:
        """The pairs of the static equilibrium of :meth:`static_deflection` (pair ``j`` is pinion
        tooth ``j``; it carries load where ``d > 0``)."""
        return self._static_solution(theta1_rad, load_nm, gear_offset, ecc)[1]

    def _static_solution(self, theta1_rad, load_nm, gear_offset, ecc):
        """``(delta, pairs)`` of the static equilibrium with the pinion at ``theta1``.

        Independent of the dynamics: with ``s = R_b1 u1 - R_b2 u2`` (the rotational part, which
        sets the gear angle ``theta_g = theta1 - s / R_b1``) the bearings give
        ``delta = s - 2 F / k_r`` with ``F = sum_j k_j max(0, delta - g_j)`` (inner
        ``scipy.optimize.brentq``), and ``s`` is the root of the pinion torque balance
        ``sum_j F_j arm1_j + 1/2 k_j' d_j^2 = M1`` (outer ``brentq``).
        """
        from scipy.optimize import brentq

        kr = self.model.params.bearing_stiffness_n_per_m
        x = np.zeros(N_STATE_DRIVE)

        def pairs_at(s_rot, delta):
            # u2 = 0, u1 = s / R_b1 (theta1 fixed through the phase), y1 = -y2 = (s - delta) / 2
            x[2] = s_rot / self.rb1
            x[0] = 0.5 * (s_rot - delta)
            x[1] = -x[0]
            return self.pairs(0.0, x, 0.0, theta1_rad - x[2], ecc, gear_offset)

        def delta_of(s_rot):
            def res(delta):
                pr = pairs_at(s_rot, delta)
                ds = np.where(pr.d > 0, pr.d, 0.0)
                return s_rot - delta - 2.0 * float(np.sum(pr.k * ds)) / kr
            return brentq(res, s_rot - 1e-2, s_rot, xtol=1e-18, rtol=1e-15)

        def torque_balance(s_rot):
            delta = delta_of(s_rot)
            pr = pairs_at(s_rot, delta)
            ds = np.where(pr.d > 0, pr.d, 0.0)
            return float(np.sum(pr.k * ds * pr.arm1 + 0.5 * pr.dk * ds**2)) - load_nm

        hi = 1e-6
        while torque_balance(hi) < 0:
            hi *= 2.0
            if hi > 1e-2:
                raise RuntimeError("static_deflection: no equilibrium within 10 mm")
        lo = 0.0
        while torque_balance(lo) >= 0:  # gaps below 0 (manufacturing deviations): contact at s = 0
            lo = 2.0 * lo - 1e-6
            if lo < -1e-2:
                raise RuntimeError("static_deflection: no equilibrium within 10 mm")
        s_rot = brentq(torque_balance, lo, hi, xtol=1e-18, rtol=1e-14)
        delta = delta_of(s_rot)
        return delta, pairs_at(s_rot, delta)

    def static_state(self, theta1_rad: float, load_nm: float, gear_offset: int = 0,
                     ecc=(0.0, 0.0, 0.0, 0.0)) -> np.ndarray:
        """A static state ``[q, 0, z, T_m]`` (14) with the pinion at ``theta1_rad`` (``u1 = 0``):
        the contact model's static deflection, bearings and couplings in equilibrium with
        ``M1 / R_b1``, the drive in equilibrium at ``T_m = M1``."""
        delta = self.static_deflection(theta1_rad, load_nm, gear_offset, ecc)
        # the linear model's equilibrium carries the same mesh force M1 / R_b1; the gear and the
        # load shaft then turn together (couplings unchanged) until the mesh deflection is the
        # contact model's (which may be < 0: a tooth that stands proud by its deviation)
        k = 1e9
        x = self.model.static_state(k, load_nm)
        shift = (delta - float(x[:N_DOF] @ self.model.w)) / self.rb2
        x[3] -= shift
        x[5] -= shift
        return np.concatenate([x, drive_initial_states(self.drive, load_nm)])


def simulate_contact_reference(cm: ContactModel, *, speed_rpm: float, load_nm: float,
                               phase_rad: float, n_samples: int, fs_hz: float,
                               ecc=(0.0, 0.0, 0.0, 0.0), method: str = "Radau",
                               rtol: float = 1e-9, atol=None, max_step: float | None = None,
                               x0: np.ndarray | None = None, naive: bool = False,
                               gear_offset: int = 0):
    """Integrate the contact model with ``scipy.integrate.solve_ivp`` (Python right-hand side)
    and return the states at ``t = n / fs_hz`` ``[n_samples, 14]`` (mechanical, then drive).

    Tight reference: ``method="Radau"``, ``rtol=1e-9``, ``atol`` 1e-14 m / 1e-12 rad and the
    velocities 1e-9, ``max_step`` a quarter of a sample.  ``naive=True``: BDF at scipy's
    default tolerances, no max_step (the speed baseline of the benchmark).
    """
    import scipy.integrate

    omega = 2 * math.pi * speed_rpm / 60.0
    if x0 is None:
        x0 = cm.static_state(phase_rad, load_nm, gear_offset, ecc)
    x0 = np.asarray(x0, dtype=float).reshape(-1)
    if x0.size == N_STATE:  # mechanical states only: the drive starts in equilibrium
        x0 = np.concatenate([x0, drive_initial_states(cm.drive, load_nm)])
    t_eval = np.arange(n_samples) / fs_hz

    def f(t, x):
        return cm.rhs(t, x, omega, load_nm, phase_rad, ecc, gear_offset)

    if naive:
        sol = scipy.integrate.solve_ivp(f, (0.0, t_eval[-1]), x0, method="BDF", t_eval=t_eval)
    else:
        if atol is None:
            atol = np.array([1e-14] * 2 + [1e-12] * 4 + [1e-9] * 2 + [1e-7] * 4 + [1e-12, 1e-9])
        sol = scipy.integrate.solve_ivp(f, (0.0, t_eval[-1]), x0, method=method, t_eval=t_eval,
                                        rtol=rtol, atol=atol,
                                        max_step=max_step if max_step else 0.25 / fs_hz)
    if not sol.success:
        raise RuntimeError(f"solve_ivp ({method}) failed: {sol.message}")
    return sol.y.T
