"""Spur-gear geometry for the potential-energy mesh-stiffness model.

All quantities are SI (metres, radians, pascals).  The tooth is the Tian (2004) / Wu, Zuo & Parey
(2008) cantilever: an involute beam that starts at the base circle.  Every section of it is labelled
by the angle ``alpha`` of the paper's Eqs. (2)-(4):

* ``alpha2`` is the half angle of the tooth on the base circle, ``pi/(2 z) + inv(alpha0)``;
* the section at ``alpha`` (``-alpha1 <= alpha <= alpha2``) has half thickness
  ``h(alpha) = R_b [(alpha2 - alpha) cos(alpha) + sin(alpha)]`` and height above the base-circle
  line (the chord of the base circle at the tooth root) ``x(alpha) = R_b [cos(alpha)
  - (alpha2 - alpha) sin(alpha) - cos(alpha2)]``; ``alpha = alpha2`` is the root, ``alpha = -alpha1``
  the contact point;
* ``alpha1`` is the angle between the contact force (along the line of action) and the normal to
  the tooth centreline.  With ``phi`` the involute roll angle of the contact point (the arc length
  of the line of action from its tangent point, divided by ``R_b``), ``alpha1 = phi - alpha2``.

The pinion drives: a pinion tooth enters mesh at its lowest contact point (where the gear's tip
circle cuts the line of action) and leaves at its own tip.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.optimize import brentq

__all__ = [
    "GearPair",
    "involute",
    "section_half_thickness",
    "section_height",
    "contact_height",
    "contact_half_thickness",
    "alpha_at_height",
    "STEEL_DENSITY_KG_PER_M3",
]

#: Density of steel (kg/m^3): the solid-disc masses and inertias of :meth:`GearPair.disc_mass_kg`.
STEEL_DENSITY_KG_PER_M3 = 7850.0


def involute(angle_rad: float) -> float:
    """Involute function ``inv(a) = tan(a) - a``."""
    return math.tan(angle_rad) - angle_rad


def section_half_thickness(alpha, alpha2: float, rb: float):
    """Half thickness ``h(alpha)`` (m) of the tooth section at ``alpha`` (paper's h_x)."""
    return rb * ((alpha2 - alpha) * np.cos(alpha) + np.sin(alpha))


def section_height(alpha, alpha2: float, rb: float):
    """Height (m) above the base-circle line of the section at ``alpha`` (0 at ``alpha2``)."""
    return rb * (np.cos(alpha) - (alpha2 - alpha) * np.sin(alpha) - math.cos(alpha2))


def contact_height(alpha1, alpha2: float, rb: float):
    """Height (m) of the contact point above the base-circle line: ``x(-alpha1)``."""
    return section_height(-np.asarray(alpha1, dtype=float), alpha2, rb)


def contact_half_thickness(alpha1, alpha2: float, rb: float):
    """Half thickness (m) of the tooth at the contact point: ``h(-alpha1)``."""
    return section_half_thickness(-np.asarray(alpha1, dtype=float), alpha2, rb)


def alpha_at_height(height_m: float, alpha2: float, rb: float, alpha_low: float) -> float:
    """Section angle ``alpha`` whose height above the base-circle line is ``height_m``.

    ``x(alpha)`` decreases monotonically on ``[alpha_low, alpha2]`` (``alpha_low = -alpha1`` of the
    tooth tip), so a bracketing root finder is exact to machine precision.  Heights at or below 0
    map to ``alpha2``; heights at or above the tip map to ``alpha_low``.
    """
    if height_m <= 0.0:
        return alpha2
    top = float(section_height(alpha_low, alpha2, rb))
    if height_m >= top:
        return alpha_low
    return brentq(lambda a: float(section_height(a, alpha2, rb)) - height_m, alpha_low, alpha2,
                  xtol=1e-15, rtol=4 * np.finfo(float).eps)


def _positive(name: str, value: float, unit: str) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"GearPair.{name} = {value!r} {unit}: expected a finite number > 0")


@dataclass(frozen=True)
class GearPair:
    """Geometry and material of a standard full-depth spur pair (pinion drives).

    Defaults: the 19/48 pair of Habbouche et al. (2025) with the gear data recalled from Wu, Zuo &
    Parey (2008) Table 1 (see ``PHYSICS_FACTS.md`` section 1.1): module 3.2 mm, 20 deg, face width
    16 mm, E = 206.8 GPa, nu = 0.3, addendum 1.0 m and dedendum 1.25 m.

    The bore (hub) radii only enter the optional Sainsot fillet-foundation term; the paper gives
    none, the defaults (10 mm pinion, 25 mm gear) are assumptions, see ``docs/stiffness.md``.
    """

    module_m: float = 3.2e-3
    teeth_pinion: int = 19
    teeth_gear: int = 48
    pressure_angle_rad: float = math.radians(20.0)
    face_width_m: float = 0.016
    youngs_modulus_pa: float = 2.068e11
    poisson_ratio: float = 0.3
    addendum_coef: float = 1.0
    dedendum_coef: float = 1.25
    bore_radius_pinion_m: float = 0.010
    bore_radius_gear_m: float = 0.025

    def __post_init__(self) -> None:
        _positive("module_m", self.module_m, "m")
        for name in ("teeth_pinion", "teeth_gear"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 5:
                raise ValueError(f"GearPair.{name} = {value!r}: expected an integer >= 5")
        if not (0.0 < self.pressure_angle_rad < math.radians(45.0)):
            raise ValueError(f"GearPair.pressure_angle_rad = {self.pressure_angle_rad!r} rad: "
                             f"expected 0 < value < pi/4")
        _positive("face_width_m", self.face_width_m, "m")
        _positive("youngs_modulus_pa", self.youngs_modulus_pa, "Pa")
        if not (-1.0 < self.poisson_ratio < 0.5):
            raise ValueError(f"GearPair.poisson_ratio = {self.poisson_ratio!r}: expected -1 < value < 0.5")
        _positive("addendum_coef", self.addendum_coef, "(x module)")
        _positive("dedendum_coef", self.dedendum_coef, "(x module)")
        _positive("bore_radius_pinion_m", self.bore_radius_pinion_m, "m")
        _positive("bore_radius_gear_m", self.bore_radius_gear_m, "m")
        for which in ("pinion", "gear"):
            if getattr(self, f"bore_radius_{which}_m") >= getattr(self, f"root_radius_{which}_m"):
                raise ValueError(
                    f"GearPair.bore_radius_{which}_m = {getattr(self, f'bore_radius_{which}_m')!r} m: "
                    f"expected < root radius {getattr(self, f'root_radius_{which}_m'):.6g} m")
        # The tooth must not be pointed below the tip and the mesh must be continuous.
        for which in ("pinion", "gear"):
            if self.tip_half_thickness_m(which) <= 0.0:
                raise ValueError(f"GearPair: the {which} tooth is pointed below its tip circle "
                                 f"(addendum_coef = {self.addendum_coef!r} too large)")
        if self.roll_start_rad <= 0.0:
            raise ValueError("GearPair: the gear tip circle reaches past the pinion's base-circle "
                             "tangent point (interference); reduce addendum_coef or use more pinion teeth")
        if self.contact_ratio < 1.0:
            raise ValueError(f"GearPair: contact ratio {self.contact_ratio:.4f} < 1 (mesh not continuous); "
                             f"expected >= 1")

    # ---- radii -------------------------------------------------------------------------------
    @property
    def pitch_radius_pinion_m(self) -> float:
        """Pitch radius of the pinion, ``m z1 / 2`` [m]."""
        return self.module_m * self.teeth_pinion / 2.0

    @property
    def pitch_radius_gear_m(self) -> float:
        """Pitch radius of the gear, ``m z2 / 2`` [m]."""
        return self.module_m * self.teeth_gear / 2.0

    @property
    def base_radius_pinion_m(self) -> float:
        """Base radius of the pinion, pitch radius x ``cos(alpha0)`` [m]."""
        return self.pitch_radius_pinion_m * math.cos(self.pressure_angle_rad)

    @property
    def base_radius_gear_m(self) -> float:
        """Base radius of the gear, pitch radius x ``cos(alpha0)`` [m]."""
        return self.pitch_radius_gear_m * math.cos(self.pressure_angle_rad)

    @property
    def tip_radius_pinion_m(self) -> float:
        """Tip (addendum) radius of the pinion, pitch radius + addendum [m]."""
        return self.pitch_radius_pinion_m + self.addendum_coef * self.module_m

    @property
    def tip_radius_gear_m(self) -> float:
        """Tip (addendum) radius of the gear, pitch radius + addendum [m]."""
        return self.pitch_radius_gear_m + self.addendum_coef * self.module_m

    @property
    def root_radius_pinion_m(self) -> float:
        """Root (dedendum) radius of the pinion, pitch radius - dedendum [m]."""
        return self.pitch_radius_pinion_m - self.dedendum_coef * self.module_m

    @property
    def root_radius_gear_m(self) -> float:
        """Root (dedendum) radius of the gear, pitch radius - dedendum [m]."""
        return self.pitch_radius_gear_m - self.dedendum_coef * self.module_m

    @property
    def center_distance_m(self) -> float:
        """Centre distance, the sum of the pitch radii [m].

        Examples
        --------
        >>> round(GearPair().center_distance_m, 6)
        0.1072
        """
        return self.pitch_radius_pinion_m + self.pitch_radius_gear_m

    # ---- per-gear helpers ----------------------------------------------------------------------
    def _pick(self, which: str, pinion, gear):
        if which == "pinion":
            return pinion
        if which == "gear":
            return gear
        raise ValueError(f"which = {which!r}: expected 'pinion' or 'gear'")

    def base_radius_m(self, which: str) -> float:
        """Base radius of one member.

        Parameters
        ----------
        which : {"pinion", "gear"}
            The member.

        Returns
        -------
        float
            Base radius [m].

        Raises
        ------
        ValueError
            For another ``which``.
        """
        return self._pick(which, self.base_radius_pinion_m, self.base_radius_gear_m)

    @property
    def hunting_period_revolutions(self) -> int:
        """Pinion revolutions after which the same pinion and gear teeth meet again,
        ``z_gear / gcd(z_pinion, z_gear)`` (48 for 19/48): in one such period every pinion tooth
        meets every gear tooth it ever meets, once."""
        return self.teeth_gear // math.gcd(self.teeth_pinion, self.teeth_gear)

    def teeth(self, which: str) -> int:
        """Number of teeth of one member.

        Parameters
        ----------
        which : {"pinion", "gear"}
            The member.

        Returns
        -------
        int
            The number of teeth.

        Raises
        ------
        ValueError
            For another ``which``.
        """
        return self._pick(which, self.teeth_pinion, self.teeth_gear)

    def root_radius_m(self, which: str) -> float:
        """Root radius of one member.

        Parameters
        ----------
        which : {"pinion", "gear"}
            The member.

        Returns
        -------
        float
            Root radius [m].

        Raises
        ------
        ValueError
            For another ``which``.
        """
        return self._pick(which, self.root_radius_pinion_m, self.root_radius_gear_m)

    def bore_radius_m(self, which: str) -> float:
        """Bore (shaft hole) radius of one member.

        Parameters
        ----------
        which : {"pinion", "gear"}
            The member.

        Returns
        -------
        float
            Bore radius [m].

        Raises
        ------
        ValueError
            For another ``which``.
        """
        return self._pick(which, self.bore_radius_pinion_m, self.bore_radius_gear_m)

    def tip_radius_m(self, which: str) -> float:
        """Tip radius of one member.

        Parameters
        ----------
        which : {"pinion", "gear"}
            The member.

        Returns
        -------
        float
            Tip radius [m].

        Raises
        ------
        ValueError
            For another ``which``.
        """
        return self._pick(which, self.tip_radius_pinion_m, self.tip_radius_gear_m)

    def half_base_angle_rad(self, which: str) -> float:
        """``alpha2 = pi / (2 z) + inv(alpha0)``: half the tooth angle on the base circle."""
        return math.pi / (2 * self.teeth(which)) + involute(self.pressure_angle_rad)

    def tip_roll_rad(self, which: str) -> float:
        """Involute roll angle of the tip corner: ``sqrt(r_a^2 - r_b^2) / r_b``."""
        ra, rb = self.tip_radius_m(which), self.base_radius_m(which)
        return math.sqrt(ra * ra - rb * rb) / rb

    def tip_half_thickness_m(self, which: str) -> float:
        """Half the tooth thickness at the tip corner of one member.

        Parameters
        ----------
        which : {"pinion", "gear"}
            The member.

        Returns
        -------
        float
            Half thickness at the tip [m].

        Raises
        ------
        ValueError
            For another ``which``.
        """
        a2 = self.half_base_angle_rad(which)
        return float(contact_half_thickness(self.tip_roll_rad(which) - a2, a2, self.base_radius_m(which)))

    def disc_mass_kg(self, which: str, density_kg_per_m3: float = STEEL_DENSITY_KG_PER_M3) -> float:
        """Mass of the gear taken as a solid steel disc of its pitch radius and the face width,
        ``rho pi r^2 b`` (the teeth above the pitch circle about fill the spaces below it); the
        19/48 pair gives 0.365 / 2.33 kg against the paper's 0.96 / 2.88 kg, which carry shafts
        and hubs as well (docs/twin.md, "Any gear pair, speed and rate")."""
        r = self._pick(which, self.pitch_radius_pinion_m, self.pitch_radius_gear_m)
        return float(density_kg_per_m3 * math.pi * r * r * self.face_width_m)

    def disc_inertia_kg_m2(self, which: str, density_kg_per_m3: float = STEEL_DENSITY_KG_PER_M3) -> float:
        """Polar moment of inertia of the same solid disc, ``m r^2 / 2``."""
        r = self._pick(which, self.pitch_radius_pinion_m, self.pitch_radius_gear_m)
        return 0.5 * self.disc_mass_kg(which, density_kg_per_m3) * r * r

    def tooth_height_m(self, which: str) -> float:
        """Height of the tip corner above the base-circle line (5.151 mm for the default pinion)."""
        a2 = self.half_base_angle_rad(which)
        return float(contact_height(self.tip_roll_rad(which) - a2, a2, self.base_radius_m(which)))

    def root_depth_below_base_m(self, which: str) -> float:
        """How far the root circle lies below the base-circle line on the centreline (may be < 0)."""
        rb, a2 = self.base_radius_m(which), self.half_base_angle_rad(which)
        return rb * math.cos(a2) - self.root_radius_m(which)

    def root_half_angle_rad(self, which: str) -> float:
        """Half angular thickness of the tooth on the root circle (Sainsot's theta_f).

        Where the root circle lies inside the base circle the flank below the base circle is taken
        radial (as in the base-circle cantilever), so theta_f = alpha2; otherwise the involute's
        angle at the root radius.
        """
        rf, rb, a2 = self.root_radius_m(which), self.base_radius_m(which), self.half_base_angle_rad(which)
        if rf <= rb:
            return a2
        return a2 - involute(math.acos(rb / rf))

    # ---- mesh kinematics -----------------------------------------------------------------------
    @property
    def line_of_action_length_m(self) -> float:
        """Distance between the two base-circle tangent points, ``a sin(alpha0)``."""
        return self.center_distance_m * math.sin(self.pressure_angle_rad)

    @property
    def roll_start_rad(self) -> float:
        """Pinion roll angle where a tooth pair enters mesh (gear tip circle on the line of action)."""
        ra2, rb2 = self.tip_radius_gear_m, self.base_radius_gear_m
        return (self.line_of_action_length_m - math.sqrt(ra2 * ra2 - rb2 * rb2)) / self.base_radius_pinion_m

    @property
    def roll_end_rad(self) -> float:
        """Pinion roll angle where a tooth pair leaves mesh (pinion tip)."""
        return self.tip_roll_rad("pinion")

    @property
    def mesh_period_rad(self) -> float:
        """Pinion rotation per tooth, ``2 pi / z1`` (18.947 deg for the default pair)."""
        return 2.0 * math.pi / self.teeth_pinion

    @cached_property
    def contact_ratio(self) -> float:
        """Transverse contact ratio: length of action / base pitch (1.6456 for the default)."""
        return (self.roll_end_rad - self.roll_start_rad) / self.mesh_period_rad

    @property
    def engagement_span_rad(self) -> float:
        """Pinion rotation over which one tooth pair stays in contact, ``eps * 2 pi / z1``."""
        return self.roll_end_rad - self.roll_start_rad

    def gear_roll_rad(self, pinion_roll_rad):
        """Gear roll angle of the same contact point: ``(a sin(alpha0) - R_b1 phi1) / R_b2``."""
        return (self.line_of_action_length_m
                - self.base_radius_pinion_m * np.asarray(pinion_roll_rad, dtype=float)) / self.base_radius_gear_m
