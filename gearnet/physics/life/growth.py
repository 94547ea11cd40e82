"""Damage laws of a gear's life: how a root crack, a spall and wear grow with load cycles.

Every law acts on the pinion (the member that fails first: it sees 2.5x the gear's cycles) and
takes the load of the interval it integrates over; a *cycle* is one mesh of one pinion tooth,
i.e. one pinion revolution.  Sources and trust marks are in docs/physics.md, "Degradation
histories" (MONITORING_FACTS sections 1-3 lay out the same formulas):

* **Root crack** - Paris & Erdogan (1963), ``da/dN = C dK^m`` above the long-crack threshold
  ``dK_th`` (no growth below it), with ``dK = sigma_F0 F(a/W) sqrt(pi a)`` for a non-reversing
  drive tooth (R = 0: ``dK = K_max``).  ``sigma_F0`` is the ISO 6336-3 nominal root stress
  (:func:`~gearnet.physics.mesh.rating.root_stress_pa` with every K factor 1: the load profile
  is the applied load), ``W = s_Fn`` the critical root chord and ``F`` the single-edge-notched
  beam factor of Srawley (1976) / Tada (:func:`senb_geometry_factor`).  Material: martensitic
  steel of Barsom & Rolfe (1987), ``C = 1.36e-10 m/cycle (MPa sqrt m)^-m``, ``m = 2.25``,
  ``dK_th = 6 MPa sqrt m`` (R < 0.1); core toughness ``K_IC = 70 MPa sqrt m`` (the low end of
  carburised-gear cores).  The crack is critical at the first of ``K_max = K_IC`` and half the
  root chord (``a = 0.5 W``, the lower end of the 0.5-0.8 W end-of-life practice, inside the
  straight-crack model's 3.94 mm at 45 degrees): the tooth then breaks off.
* **Spall** - the pitted area grows exponentially with cycles after initiation (Rosado et al.
  2010 / Arakere et al. 2010 for rolling-bearing spalls; Feng et al. 2021 for gear pitting
  density), ``A(N) = A_0 exp(lambda N)``, with the rate scaled by the contact stress as ISO
  6336-2's life factor below the knee scales life, ``lambda = lambda_ref (sigma_H /
  sigma_H,ref)^13.2``.  Failure at 4 % of one tooth's active flank (the FZG/FVA pitting test's
  stop).  ``lambda_ref`` is a stated model choice, not a literature constant (no source fixes
  it for this pair).
* **Wear** - Archard (1953) at the point that wears fastest, the start of the pinion's active
  profile (its root side; a two-pair zone, half the load): per mesh ``dh = k p_mean s`` with the
  Hertz line-contact mean pressure ``p_mean = pi p_0 / 4`` and the slip distance ``s = 2 a_H
  |v1 - v2| / v1`` (Flodin & Andersson 1997).  ``dh`` is linear in the load.  Failure when the
  wear reaches the pinion's hardened case depth.

:func:`hertz_line_contact` gives ``p_0`` and ``a_H`` (Johnson 1985) for both the wear and the
spall depth (the depth of the largest subsurface shear stress, ``0.786 a_H``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..checks import check_number
from ..mesh.geometry import GearPair
from ..mesh.rating import DesignFactors, contact_stress_pa, root_section, root_stress_pa

__all__ = ["ArchardWear", "ParisLaw", "SpallGrowth", "active_flank_area_m2", "archard_root_wear_m_per_cycle",
           "root_chord_m",
           "critical_crack_depth_m", "crack_growth_rate_m_per_cycle", "grow_crack", "hertz_line_contact",
           "nominal_root_stress_pa", "pinion_contact_stress_pa", "senb_geometry_factor",
           "spall_depth_m", "stress_intensity_mpa_sqrt_m"]

#: Depth of the largest subsurface shear stress below a Hertz line contact, in units of its
#: semi-width (Johnson 1985, section 4.2: 0.786 b).
MAX_SHEAR_DEPTH_PER_SEMI_WIDTH = 0.786


@dataclass(frozen=True)
class ParisLaw:
    """Fatigue crack growth ``da/dN = C dK^m`` above ``dK_th`` (Paris & Erdogan 1963).

    Parameters
    ----------
    c_m_per_cycle : float
        ``C`` [m/cycle with dK in MPa sqrt(m)]; Barsom & Rolfe's martensitic steels 1.36e-10.
    exponent : float
        ``m``; 2.25 for the same class.
    threshold_mpa_sqrt_m : float
        Long-crack threshold ``dK_th`` [MPa sqrt(m)]; 6.0 for R < 0.1 (Barsom & Rolfe).
    toughness_mpa_sqrt_m : float
        Fracture toughness ``K_IC`` [MPa sqrt(m)]; 70, the low end of carburised-gear cores.
    initial_depth_m : float
        The crack at initiation [m]: 1 mm, past the hardened case (0.48 mm) and the short-crack
        regime (below about 0.5 mm), where long-crack growth starts.
    critical_fraction_of_chord : float
        End of life at this fraction of the root chord ``W = s_Fn`` (0.5) unless ``K_IC`` comes
        first.
    """

    c_m_per_cycle: float = 1.36e-10
    exponent: float = 2.25
    threshold_mpa_sqrt_m: float = 6.0
    toughness_mpa_sqrt_m: float = 70.0
    initial_depth_m: float = 1.0e-3
    critical_fraction_of_chord: float = 0.5

    def __post_init__(self) -> None:
        check_number("data.life.crack", "c_m_per_cycle", self.c_m_per_cycle, lo=0.0, lo_open=True)
        check_number("data.life.crack", "exponent", self.exponent, lo=0.0, lo_open=True)
        check_number("data.life.crack", "threshold_mpa_sqrt_m", self.threshold_mpa_sqrt_m, lo=0.0)
        check_number("data.life.crack", "toughness_mpa_sqrt_m", self.toughness_mpa_sqrt_m, lo=0.0, lo_open=True)
        check_number("data.life.crack", "initial_depth_m", self.initial_depth_m, lo=0.0, lo_open=True)
        check_number("data.life.crack", "critical_fraction_of_chord", self.critical_fraction_of_chord, lo=0.0,
                     hi=0.95, lo_open=True)


@dataclass(frozen=True)
class SpallGrowth:
    """Exponential spall growth ``A(N) = A_0 exp(lambda N)``, ``lambda = lambda_ref (sigma_H /
    sigma_ref)^p``.

    Parameters
    ----------
    initial_diameter_m : float
        The spall at initiation [m]: 0.5 mm across (initial pits under about 0.5 mm, Gear
        Solutions' pitting nomenclature).
    rate_per_cycle : float
        ``lambda_ref`` [1/cycle] at ``reference_stress_pa``: 2.5e-5, a stated choice (a spall
        then grows from initiation to failure in about 1.7 h at half the design load).
    reference_stress_pa : float
        ``sigma_ref`` [Pa]; None: the pinion's contact stress at the histories' mean load.
    stress_exponent : float
        ``p``: 13.2, the slope of ISO 6336-2's life factor ``Z_NT`` below the knee (N ~
        sigma_H^-13.2) for case-hardened steel.
    failure_flank_fraction : float
        Failure when the spall covers this share of one tooth's active flank (0.04, the FZG/FVA
        pitting test's stop).
    """

    initial_diameter_m: float = 0.5e-3
    rate_per_cycle: float = 2.5e-5
    reference_stress_pa: float | None = None
    stress_exponent: float = 13.2
    failure_flank_fraction: float = 0.04

    def __post_init__(self) -> None:
        check_number("data.life.spall", "initial_diameter_m", self.initial_diameter_m, lo=0.0, lo_open=True)
        check_number("data.life.spall", "rate_per_cycle", self.rate_per_cycle, lo=0.0, lo_open=True)
        if self.reference_stress_pa is not None:
            check_number("data.life.spall", "reference_stress_pa", self.reference_stress_pa, lo=0.0, lo_open=True)
        check_number("data.life.spall", "stress_exponent", self.stress_exponent, lo=0.0)
        check_number("data.life.spall", "failure_flank_fraction", self.failure_flank_fraction, lo=0.0, hi=1.0,
                     lo_open=True)


@dataclass(frozen=True)
class ArchardWear:
    """Archard wear at the start of the pinion's active profile, ``dh = k p_mean s`` per mesh.

    Parameters
    ----------
    coefficient_m2_per_n : float
        The dimensional wear coefficient ``k = K / H`` [m^2/N] after initiation: 1.4e-14, a
        dimensionless ``K = 1e-4`` on a carburised surface of ``H = 7 GPa`` - the regime between
        mild lubricated wear (``K <= 1e-6``) and severe unlubricated wear (``K ~ 1e-2``) that a
        contaminated or starved lubricant gives.  Initiation is that change of regime; the mild
        wear before it (``k ~ 1e-17``, 0.3 um/h at 69.6 N m) is neglected.
    failure_depth_m : float | None
        Failure at this depth [m] at the pinion root; None: the hardened case depth
        (``physics.case_depth_m``, 0.15 m = 0.48 mm): worn through the case.
    """

    coefficient_m2_per_n: float = 1.4e-14
    failure_depth_m: float | None = None

    def __post_init__(self) -> None:
        check_number("data.life.wear", "coefficient_m2_per_n", self.coefficient_m2_per_n, lo=0.0, lo_open=True)
        if self.failure_depth_m is not None:
            check_number("data.life.wear", "failure_depth_m", self.failure_depth_m, lo=0.0, lo_open=True)


# -- crack --------------------------------------------------------------------------------------
def senb_geometry_factor(alpha: float | np.ndarray) -> float | np.ndarray:
    """The single-edge-notched beam factor in bending, ``F(alpha)``, ``alpha = a / W`` in [0, 1):
    ``[1.99 - alpha (1 - alpha)(2.15 - 3.93 alpha + 2.7 alpha^2)] / [sqrt(pi) (1 + 2 alpha)(1 -
    alpha)^1.5]`` (Srawley 1976; Tada's handbook), so that ``K = sigma F sqrt(pi a)``.  F(0) =
    1.122, F(0.5) = 1.42, F(0.8) = 4.54."""
    a = np.asarray(alpha, dtype=float)
    if np.any(~np.isfinite(a)) or np.any(a < 0) or np.any(a >= 1):
        raise ValueError(f"senb_geometry_factor: alpha = {alpha!r}: expected a / W in [0, 1)")
    f = (1.99 - a * (1 - a) * (2.15 - 3.93 * a + 2.7 * a * a)) / (math.sqrt(math.pi) * (1 + 2 * a) * (1 - a) ** 1.5)
    return float(f) if np.ndim(alpha) == 0 else f


def nominal_root_stress_pa(pair: GearPair, torque_nm: float) -> float:
    """The pinion's nominal ISO 6336-3 root stress ``sigma_F0 = F_t / (b m) Y_F Y_S`` [Pa] at
    pinion torque ``torque_nm`` [N m] (every K factor 1; 1.865 MPa per N m for the default pair)."""
    return root_stress_pa(pair, torque_nm, DesignFactors.nominal())


def stress_intensity_mpa_sqrt_m(depth_m: float, stress_pa: float, chord_m: float,
                                factor: float | None = None) -> float:
    """``K = sigma F sqrt(pi a)`` [MPa sqrt(m)] of a root crack ``depth_m`` deep [m] under the
    root stress ``stress_pa`` [Pa]; ``F`` the single-edge-notched beam factor at ``a / chord_m``,
    or the constant ``factor`` if given."""
    f = senb_geometry_factor(depth_m / chord_m) if factor is None else factor
    return stress_pa * 1e-6 * f * math.sqrt(math.pi * depth_m)


def crack_growth_rate_m_per_cycle(depth_m: float, stress_pa: float, chord_m: float, law: ParisLaw,
                                  factor: float | None = None) -> float:
    """Paris' ``da/dN`` [m/cycle] at ``depth_m``; 0 below the threshold ``dK_th``."""
    dk = stress_intensity_mpa_sqrt_m(depth_m, stress_pa, chord_m, factor)
    return 0.0 if dk <= law.threshold_mpa_sqrt_m else law.c_m_per_cycle * dk**law.exponent


def critical_crack_depth_m(stress_pa: float, chord_m: float, law: ParisLaw) -> float:
    """The depth at which the tooth breaks [m]: the first of ``K_max = K_IC`` (solved with
    :func:`scipy.optimize.brentq`) and ``critical_fraction_of_chord x chord_m``."""
    from scipy.optimize import brentq

    limit = law.critical_fraction_of_chord * chord_m
    excess = lambda a: stress_intensity_mpa_sqrt_m(a, stress_pa, chord_m) - law.toughness_mpa_sqrt_m  # noqa: E731
    if excess(limit) <= 0:
        return limit
    return float(brentq(excess, 1e-9 * chord_m, limit, xtol=1e-12))


def grow_crack(depth_m: float, cycles: float, stress_pa: float, chord_m: float, law: ParisLaw, *,
               stop_m: float | None = None, factor: float | None = None) -> tuple[float, float]:
    """Integrate Paris' law over ``cycles`` at a constant root stress ``stress_pa`` [Pa].

    Parameters
    ----------
    depth_m : float
        The crack at the start [m].
    cycles : float
        Load cycles to integrate over (>= 0).
    stress_pa, chord_m : float
        The root stress [Pa] and the root chord ``W`` [m].
    law : ParisLaw
        The material.
    stop_m : float, optional
        Stop when the crack reaches this depth [m] (the critical depth).
    factor : float, optional
        A constant geometry factor instead of the single-edge-notched beam's ``F(a/W)``.

    Returns
    -------
    (depth_m, cycles_used) : tuple of float
        The crack after the cycles (``stop_m`` if reached) and the cycles it took (``cycles``
        unless it stopped earlier).  Below the threshold the crack does not grow.

    Notes
    -----
    ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-10) on ``a(N)``, with a terminal event at
    ``stop_m``.
    """
    from scipy.integrate import solve_ivp

    check_number("grow_crack", "cycles", cycles, lo=0.0)
    if cycles == 0 or crack_growth_rate_m_per_cycle(depth_m, stress_pa, chord_m, law, factor) == 0.0:
        return depth_m, float(cycles)
    if stop_m is not None and depth_m >= stop_m:
        return depth_m, 0.0
    top = stop_m if stop_m is not None else 0.999 * chord_m

    def rate(_n, a):
        return [crack_growth_rate_m_per_cycle(min(float(a[0]), top), stress_pa, chord_m, law, factor)]

    def reached(_n, a):
        return float(a[0]) - top

    reached.terminal, reached.direction = True, 1.0
    sol = solve_ivp(rate, (0.0, float(cycles)), [depth_m], rtol=1e-10, atol=1e-15, events=reached)
    if sol.t_events[0].size:
        return float(top), float(sol.t_events[0][0])
    return float(sol.y[0, -1]), float(cycles)


# -- contact: Hertz, spall, wear ----------------------------------------------------------------
def hertz_line_contact(pair: GearPair, torque_nm: float, pinion_roll_m: float,
                       share: float = 1.0) -> tuple[float, float]:
    """``(p_0 [Pa], a_H [m])`` of the Hertz line contact at a point of the line of action
    ``pinion_roll_m`` [m] from the pinion's base-tangent point, carrying ``share`` of the pinion
    torque ``torque_nm`` [N m] (Johnson 1985): ``w = share T / (R_b1 b)``, ``1/R' = 1/rho_1 +
    1/rho_2``, ``p_0 = sqrt(w E* / (pi R'))``, ``a_H = sqrt(4 w R' / (pi E*))``."""
    n1n2 = pair.center_distance_m * math.sin(pair.pressure_angle_rad)
    rho1, rho2 = pinion_roll_m, n1n2 - pinion_roll_m
    if not (0 < rho1 < n1n2):
        raise ValueError(f"pinion_roll_m = {pinion_roll_m!r}: expected a point between the base-tangent "
                         f"points, 0 < rho < {n1n2:.6g} m")
    w = share * torque_nm / (pair.base_radius_pinion_m * pair.face_width_m)
    r_eff = rho1 * rho2 / (rho1 + rho2)
    e_star = pair.youngs_modulus_pa / (2.0 * (1.0 - pair.poisson_ratio**2))
    return math.sqrt(w * e_star / (math.pi * r_eff)), math.sqrt(4.0 * w * r_eff / (math.pi * e_star))


def _rolls(pair: GearPair) -> tuple[float, float, float]:
    """Pinion roll distances [m] from its base-tangent point: start of active profile, pitch
    point, tip."""
    n1n2 = pair.center_distance_m * math.sin(pair.pressure_angle_rad)
    tip_gear = math.sqrt(pair.tip_radius_gear_m**2 - pair.base_radius_gear_m**2)
    tip = math.sqrt(pair.tip_radius_pinion_m**2 - pair.base_radius_pinion_m**2)
    pitch = pair.pitch_radius_pinion_m * math.sin(pair.pressure_angle_rad)
    return n1n2 - tip_gear, pitch, tip


def archard_root_wear_m_per_cycle(pair: GearPair, torque_nm: float, speed_rpm: float, law: ArchardWear) -> float:
    """Archard wear per mesh [m] at the start of the pinion's active profile (two pairs in
    contact: half the load): ``k p_mean s``, ``s = 2 a_H |v1 - v2| / v1`` (0.047 um/h at 11 N m,
    1200 rpm and ``k = 1e-17`` for the default pair, MONITORING_FACTS section 3)."""
    sap, _, _ = _rolls(pair)
    n1n2 = pair.center_distance_m * math.sin(pair.pressure_angle_rad)
    p0, a_h = hertz_line_contact(pair, torque_nm, sap, share=0.5)
    w1 = speed_rpm * 2.0 * math.pi / 60.0
    w2 = w1 * pair.teeth_pinion / pair.teeth_gear
    v1, v2 = w1 * sap, w2 * (n1n2 - sap)
    slip_m = 2.0 * a_h * abs(v1 - v2) / v1
    return law.coefficient_m2_per_n * (math.pi * p0 / 4.0) * slip_m


def active_flank_area_m2(pair: GearPair) -> float:
    """One pinion tooth's active flank [m^2]: the face width times the involute arc from the
    start of the active profile to the tip, ``(rho_tip^2 - rho_SAP^2) / (2 R_b1)``."""
    sap, _, tip = _rolls(pair)
    return pair.face_width_m * (tip**2 - sap**2) / (2.0 * pair.base_radius_pinion_m)


def spall_depth_m(pair: GearPair, torque_nm: float) -> float:
    """A spall's depth [m]: the depth of the largest subsurface shear stress under the pitch
    point at ``torque_nm`` [N m] (single pair), ``0.786 a_H`` (Johnson 1985; Ding & Rieger 2003:
    spalls grow from subsurface cracks)."""
    _, pitch, _ = _rolls(pair)
    return MAX_SHEAR_DEPTH_PER_SEMI_WIDTH * hertz_line_contact(pair, torque_nm, pitch)[1]


def pinion_contact_stress_pa(pair: GearPair, torque_nm: float) -> float:
    """The pinion's nominal ISO 6336-2 contact stress ``sigma_H`` [Pa] (every K factor 1) at
    ``torque_nm`` [N m]."""
    return contact_stress_pa(pair, torque_nm, DesignFactors.nominal())


def root_chord_m(pair: GearPair) -> float:
    """The pinion's critical root chord ``W = s_Fn`` [m] (ISO 6336-3, 30-degree tangents)."""
    return root_section(pair, "pinion").s_fn_m
