"""The paper's five pinion faults (Habbouche et al. 2025, section 2.2-2.5 and Table 1).

Each fault is a frozen dataclass (hashable, so results can be cached by it) whose defaults are the
paper's severities.  A fault describes how it changes one pinion tooth (``all_teeth`` is true only
for wear) through four hooks that :mod:`gearnet.physics.mesh.stiffness` calls:

* ``height_breaks(pair)`` - heights above the base-circle line where the section properties jump
  (the quadrature splits there);
* ``section(pair, x, h)`` - second moment ``I`` (m^4), shear area and axial area (m^2) of the tooth
  section at height ``x`` whose (possibly worn) half thickness is ``h``;
* ``contact_width(pair, d)`` - face width (m) that carries the Hertzian contact at contact height
  ``d``;
* ``wear_m`` - the largest material loss per flank (m), and ``wear_at_height(pair, x)`` /
  ``wear_at_roll(pair, phi1)`` its depth along the profile; only :class:`SurfaceWear` sets them.

Heights are measured along the tooth centreline from the base-circle line (the chord of the base
circle at the tooth root), where the paper's cantilever starts.  ``validate(pair)`` checks the
severity against the tooth geometry and raises ``ValueError`` naming the field, its value and the
valid range.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .geometry import GearPair, alpha_at_height, contact_height, section_half_thickness

__all__ = [
    "FAULT_NAMES",
    "Fault",
    "Healthy",
    "BrokenTooth",
    "RootCrack",
    "ChippedTooth",
    "Pitting",
    "SurfaceWear",
    "make_fault",
    "WEAR_DISTRIBUTIONS",
    "archard_sliding_factor",
]

FAULT_NAMES: tuple[str, ...] = ("healthy", "broken", "crack", "chipped", "pitting", "wear")


def _check_number(cls: str, field: str, value, lo: float, hi: float, unit: str,
                  lo_open: bool = False, hi_open: bool = False) -> None:
    ok = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool)
    ok = ok and math.isfinite(value)
    if ok:
        ok = (value > lo if lo_open else value >= lo) and (value < hi if hi_open else value <= hi)
    if not ok:
        left = "(" if lo_open else "["
        right = ")" if hi_open else "]"
        raise ValueError(f"{cls}.{field} = {value!r} {unit}: expected a value in "
                         f"{left}{lo:.6g}, {hi:.6g}{right} {unit}")


def _half_thickness_at_height(pair: GearPair, height_m: float) -> float:
    """Half thickness (m) of the healthy pinion tooth at a height above the base-circle line."""
    rb, a2 = pair.base_radius_pinion_m, pair.half_base_angle_rad("pinion")
    a_tip = -(pair.roll_end_rad - a2)
    return float(section_half_thickness(alpha_at_height(height_m, a2, rb, a_tip), a2, rb))


@dataclass(frozen=True)
class Fault:
    """Base class: a healthy tooth.  Subclasses override the hooks they change."""

    name: ClassVar[str] = "healthy"
    all_teeth: ClassVar[bool] = False  # True: the change applies to every pinion tooth (wear)
    missing: ClassVar[bool] = False  # True: the faulty tooth carries no load (broken)

    @property
    def wear_m(self) -> float:
        """The largest wear depth per flank [m] (0 but for :class:`SurfaceWear`)."""
        return 0.0

    def validate(self, pair: GearPair) -> None:  # noqa: B027 - healthy has nothing to check
        """Raise ``ValueError`` if the severity does not fit ``pair``'s pinion tooth."""

    def height_breaks(self, pair: GearPair) -> tuple[float, ...]:
        """Heights above the base-circle line [m] where the tooth's section changes abruptly (the
        stiffness integral splits its quadrature there); none for a healthy tooth."""
        return ()

    def section(self, pair: GearPair, x, h):
        """``(I [m^4], shear area [m^2], axial area [m^2])`` of the section at height ``x`` [m] of
        half thickness ``h`` [m]; healthy: the rectangle 2h x L, ``I = 2 h^3 L / 3``, ``A = 2 h L``."""
        L = pair.face_width_m
        area = 2.0 * h * L
        return 2.0 * h**3 * L / 3.0, area, area

    def contact_width(self, pair: GearPair, d):
        """Face width in Hertzian contact [m] at contact heights ``d`` [m] (healthy: the face
        width ``L``)."""
        return np.full(np.shape(d), pair.face_width_m)

    def wear_at_height(self, pair: GearPair, x):
        """Wear depth (m) per flank at section height ``x``: ``wear_m`` everywhere unless a
        fault distributes it (:class:`SurfaceWear`)."""
        return np.full(np.shape(x), self.wear_m)

    def wear_at_roll(self, pair: GearPair, pinion_roll_rad):
        """Wear depth (m) of the flank point of pinion roll ``phi1`` (the contact model's gap)."""
        return np.full(np.shape(pinion_roll_rad), self.wear_m)

    def severity(self) -> dict[str, float]:
        """The fault's parameters as a plain dict (for reports)."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Healthy(Fault):
    """No fault: paper Eqs. (1)-(6)."""

    name: ClassVar[str] = "healthy"


@dataclass(frozen=True)
class BrokenTooth(Fault):
    """Broken pinion tooth: a fraction ``loss_fraction`` of it lost (paper Eq. 7 at 1.0).

    ``loss_fraction`` f in (0, 1]; 1.0 (default) is the paper's missing tooth: the tooth's pair
    contributes nothing, so k_t = 0 while it would be the only one in mesh and k_t equals the other
    pair's stiffness while it would share the load (PHYSICS_FACTS section 7.3).  ``loss_mode``:

    * ``"height"`` - the tooth is broken off from the tip down by ``f`` x the whole depth
      ``(addendum + dedendum) m`` (2.25 m = 7.2 mm for the default pair).  While contact lasts
      the pair's stiffness is unchanged, but contact ends where the line of action meets the
      reduced tip circle ``r_a1 - dh`` (CONTACT_FACTS section 4).  Up to 38.5 % only
      double-contact share is lost; from 68.8 % the whole active flank is gone (same as 1.0).
    * ``"width"`` - ``f`` of the face width is lost: every term of the potential-energy pair
      stiffness is proportional to the width, so ``k = (1 - f) k_healthy`` exactly.
    """

    name: ClassVar[str] = "broken"
    loss_fraction: float = 1.0
    loss_mode: str = "height"

    def __post_init__(self) -> None:
        _check_number("BrokenTooth", "loss_fraction", self.loss_fraction, 0.0, 1.0, "(fraction)",
                      lo_open=True)
        if self.loss_mode not in ("height", "width"):
            raise ValueError(f"BrokenTooth.loss_mode = {self.loss_mode!r}: expected 'height' "
                             f"(from the tip) or 'width' (face width)")

    @property
    def missing(self) -> bool:  # type: ignore[override]
        """True when the tooth carries no load at all (the paper's missing tooth)."""
        return self.loss_fraction >= 1.0

    def height_loss_m(self, pair: GearPair) -> float:
        """Radial height lost from the tip (m); 0 in ``width`` mode."""
        if self.loss_mode != "height":
            return 0.0
        return self.loss_fraction * (pair.addendum_coef + pair.dedendum_coef) * pair.module_m

    def contact_end_roll_rad(self, pair: GearPair) -> float:
        """Pinion roll angle where the broken tooth's contact ends (the reduced tip circle meets
        the line of action); ``-inf`` when no active flank is left."""
        ra = pair.tip_radius_pinion_m - self.height_loss_m(pair)
        rb = pair.base_radius_pinion_m
        if self.missing or ra <= rb:
            return -math.inf
        end = math.sqrt(ra * ra - rb * rb) / rb
        return end if end > pair.roll_start_rad else -math.inf

    @property
    def pair_stiffness_factor(self) -> float:
        """Factor on the whole pair stiffness: ``1 - f`` in ``width`` mode (the pair's contact
        line, hence every compliance term of both teeth, spans the remaining width), else 1."""
        return 1.0 - self.loss_fraction if self.loss_mode == "width" else 1.0


@dataclass(frozen=True)
class RootCrack(Fault):
    """Straight root crack of depth ``q`` (``depth_m``) at ``mu`` (``angle_rad``) to the centreline.

    Paper Eqs. (8)-(14); defaults q = 2.34 mm, mu = 45 deg (Table 1).  The crack starts at the
    base-circle point of the loaded flank and runs inward, so its tip lies ``h_c = R_b1 sin(alpha2)
    - q sin(mu)`` from the centreline (Eq. 11) at height ``g_c = q cos(mu)``.  Sections below the
    crack-tip height (``alpha_g <= alpha <= alpha2``, ``alpha_g`` solved from ``x(alpha_g) = g_c``)
    keep only the part between the far flank and the crack line: ``I = (h + h_c)^3 L / 12`` and shear
    area ``(h + h_c) L`` (Eqs. 12, 14: coefficient 2.4 instead of 1.2).  Readings implemented
    (PHYSICS_FACTS section 7.4): the axial compliance k_a stays healthy, as the paper's text says
    ("k_h and k_a are calculated as in the healthy state"), not the modified Eq. (13); valid while
    ``h_c > 0``, i.e. ``q < R_b1 sin(alpha2) / sin(mu)`` (3.94 mm at 45 deg for the default pair).
    """

    name: ClassVar[str] = "crack"
    depth_m: float = 2.34e-3
    angle_rad: float = math.pi / 4

    def __post_init__(self) -> None:
        _check_number("RootCrack", "angle_rad", self.angle_rad, 0.0, math.pi / 2, "rad",
                      lo_open=True, hi_open=True)
        _check_number("RootCrack", "depth_m", self.depth_m, 0.0, math.inf, "m", hi_open=True)

    def _root_half_thickness(self, pair: GearPair) -> float:
        return pair.base_radius_pinion_m * math.sin(pair.half_base_angle_rad("pinion"))

    def crack_tip_offset_m(self, pair: GearPair) -> float:
        """``h_c``: distance of the crack tip from the tooth centreline (Eq. 11)."""
        return self._root_half_thickness(pair) - self.depth_m * math.sin(self.angle_rad)

    def crack_tip_height_m(self, pair: GearPair) -> float:
        """``g_c = q cos(mu)``: height of the crack tip above the base-circle line."""
        return self.depth_m * math.cos(self.angle_rad)

    def validate(self, pair: GearPair) -> None:
        """Refuse a crack whose tip passes the centreline: ``q < R_b1 sin(alpha2) / sin(mu)``."""
        q_max = self._root_half_thickness(pair) / math.sin(self.angle_rad)
        _check_number("RootCrack", "depth_m", self.depth_m, 0.0, q_max, "m", hi_open=True)

    def height_breaks(self, pair: GearPair) -> tuple[float, ...]:
        """The crack tip's height ``g_c`` [m]."""
        return (self.crack_tip_height_m(pair),)

    def section(self, pair: GearPair, x, h):
        """Below the crack tip the part between the far flank and the crack line,
        ``I = (h + h_c)^3 L / 12`` and shear area ``(h + h_c) L``; the axial area stays healthy."""
        L = pair.face_width_m
        i_ok, a_ok, _ = super().section(pair, x, h)
        hc = self.crack_tip_offset_m(pair)
        cracked = x <= self.crack_tip_height_m(pair)
        width = h + hc
        i_sec = np.where(cracked, width**3 * L / 12.0, i_ok)
        a_shear = np.where(cracked, width * L, a_ok)
        return i_sec, a_shear, a_ok  # axial area healthy (k_a unchanged)


@dataclass(frozen=True)
class ChippedTooth(Fault):
    """Chipped tip corner, ``b`` (``height_m``) down the tooth height by ``z`` (``width_m``) across
    the face.

    Paper Eqs. (15)-(17); defaults b = 2.5 mm, z = 8 mm (sweep b = 2, 2.25, 2.5, 3 mm).  Reading of
    the flattened Eq. (16) (PHYSICS_FACTS section 7.5): a hyperbolic chip edge,
    ``L_c = L - z d_h / b + z d_h (d_h - b) / (b d_c)`` for ``d_h - b < d_c <= d_h`` and ``L``
    below, where ``d_c`` is the contact height above the base-circle line and ``d_h`` the tooth
    height (tip corner, 5.151 mm for the default pinion).  It gives ``L_c = L`` at the chip's lower
    edge and ``L - z`` at the tip.  Only the Hertzian stiffness changes (paper); bending, shear and
    axial stay healthy.
    """

    name: ClassVar[str] = "chipped"
    height_m: float = 2.5e-3
    width_m: float = 8e-3

    def __post_init__(self) -> None:
        _check_number("ChippedTooth", "height_m", self.height_m, 0.0, math.inf, "m", hi_open=True)
        _check_number("ChippedTooth", "width_m", self.width_m, 0.0, math.inf, "m", hi_open=True)

    def validate(self, pair: GearPair) -> None:
        """Refuse a chip taller than the tooth or at least as wide as the face."""
        _check_number("ChippedTooth", "height_m", self.height_m, 0.0, pair.tooth_height_m("pinion"), "m")
        _check_number("ChippedTooth", "width_m", self.width_m, 0.0, pair.face_width_m, "m", hi_open=True)

    def contact_width(self, pair: GearPair, d):
        """``L`` below the chip, the hyperbolic chip edge of Eq. (16) above ``d_h - b`` (``L - z``
        at the tip) [m]."""
        L, b, z = pair.face_width_m, self.height_m, self.width_m
        d = np.asarray(d, dtype=float)
        if b == 0.0 or z == 0.0:
            return np.full(d.shape, L)
        dh = pair.tooth_height_m("pinion")
        chipped = d > dh - b
        safe_d = np.where(chipped, d, dh)
        return np.where(chipped, L - z * dh / b + z * dh * (dh - b) / (b * safe_d), L)


@dataclass(frozen=True)
class Pitting(Fault):
    """``n`` (``count``) cylindrical pits of radius ``r`` and depth ``delta`` on the loaded flank.

    Paper Eqs. (18)-(25) after Liang et al. (2016); Table 1 defaults n = 1, r = 1 mm,
    delta = 1 mm, location u = 0.7 mm (sweep n = 3, 6, 9, 12).  Readings implemented
    (PHYSICS_FACTS section 7.6): ``height_m`` (u) is the height of the (first) pit row's centre above
    the base-circle line.  A pit of radius r centred at height u removes, at a section of height x
    with ``|x - u| < r``, a strip ``w = 2 sqrt(r^2 - (x - u)^2)`` wide (across the face) and delta
    deep (into the tooth).  Section properties use the parallel-axis theorem about the shifted
    centroid (``I = I_full - I_pits - A e^2``; the bending moment arm is not shifted), shear and
    axial use the reduced area, and the Hertzian contact width is ``L - sum w`` at the contact
    height.

    Layout (the paper does not give one; nine or twelve 1 mm pits do not fit across a 16 mm face):
    pits are placed in rows across the face, row k centred at ``u + 2 r k`` (rows touch, stacked up
    the flank).  Rows are filled in order, each with ``per_row`` pits (default: the most that leave a
    positive contact width, the largest m with ``2 r m < L``; 7 for r = 1 mm, L = 16 mm), the last
    row takes the remainder.  Adding pits therefore only adds material removal (the layout for n is
    contained in the layout for n + 1), which makes the stiffness fall monotonically with n.  A layout
    whose top row reaches above the tip corner, whose lowest pit reaches below the root circle, or
    whose depth is not less than the tooth's half thickness at the top of the pitted band is a
    ``ValueError``.  Pit material below the base-circle line lies outside the modelled cantilever
    and is ignored.
    """

    name: ClassVar[str] = "pitting"
    count: int = 1
    radius_m: float = 1e-3
    depth_m: float = 1e-3
    height_m: float = 0.7e-3
    per_row: int | None = None

    def __post_init__(self) -> None:
        if isinstance(self.count, bool) or not isinstance(self.count, (int, np.integer)) or self.count < 0:
            raise ValueError(f"Pitting.count = {self.count!r}: expected an integer >= 0")
        _check_number("Pitting", "radius_m", self.radius_m, 0.0, math.inf, "m", lo_open=True, hi_open=True)
        _check_number("Pitting", "depth_m", self.depth_m, 0.0, math.inf, "m", lo_open=True, hi_open=True)
        _check_number("Pitting", "height_m", self.height_m, -math.inf, math.inf, "m", True, True)
        if self.per_row is not None and (isinstance(self.per_row, bool)
                                         or not isinstance(self.per_row, (int, np.integer))
                                         or self.per_row < 1):
            raise ValueError(f"Pitting.per_row = {self.per_row!r}: expected None or an integer >= 1")

    def row_capacity(self, pair: GearPair) -> int:
        """Most pits of this radius in one row that still leave a positive contact width."""
        return max(math.ceil(pair.face_width_m / (2.0 * self.radius_m)) - 1, 0)

    def rows(self, pair: GearPair) -> tuple[tuple[float, int], ...]:
        """The layout: ``((centre height m, pits in row), ...)``, lowest row first."""
        if self.count == 0:
            return ()
        per = self.per_row if self.per_row is not None else self.row_capacity(pair)
        if per < 1:
            raise ValueError(f"Pitting.radius_m = {self.radius_m!r} m: a pit 2r = {2 * self.radius_m:.6g} m "
                             f"wide leaves no contact width on a face of {pair.face_width_m:.6g} m; "
                             f"expected radius_m < {pair.face_width_m / 2:.6g} m")
        n_rows = math.ceil(self.count / per)
        out = []
        for k in range(n_rows):
            out.append((self.height_m + 2.0 * self.radius_m * k, min(per, self.count - k * per)))
        return tuple(out)

    def validate(self, pair: GearPair) -> None:
        """Refuse a layout that does not fit: more pits per row than the face holds, rows above the
        tip corner, a pit below the root circle, or pits not shallower than the half thickness."""
        if self.count == 0:
            return
        cap = self.row_capacity(pair)
        if self.per_row is not None and self.per_row > cap:
            raise ValueError(f"Pitting.per_row = {self.per_row!r}: {self.per_row} pits of radius "
                             f"{self.radius_m:.6g} m do not fit across the face "
                             f"({pair.face_width_m:.6g} m) with a positive contact width; "
                             f"expected 1 <= per_row <= {cap}")
        rows = self.rows(pair)
        top = rows[-1][0] + self.radius_m
        tip = pair.tooth_height_m("pinion")
        if top > tip:
            raise ValueError(f"Pitting: count = {self.count} pits in {len(rows)} row(s) from height_m = "
                             f"{self.height_m:.6g} m reach {top:.6g} m above the base-circle line, "
                             f"outside the flank (tip at {tip:.6g} m); expected height_m + "
                             f"r (2 rows - 1) <= {tip:.6g} m")
        bottom = self.height_m - self.radius_m
        root = -pair.root_depth_below_base_m("pinion")
        if bottom < root:
            raise ValueError(f"Pitting.height_m = {self.height_m!r} m: the pit reaches {bottom:.6g} m, "
                             f"below the root circle ({root:.6g} m from the base-circle line); "
                             f"expected height_m >= {root + self.radius_m:.6g} m")
        h_top = _half_thickness_at_height(pair, max(top, 0.0))
        if self.depth_m >= h_top:
            raise ValueError(f"Pitting.depth_m = {self.depth_m!r} m: expected < {h_top:.6g} m, the "
                             f"tooth's half thickness at the top of the pitted band")

    def height_breaks(self, pair: GearPair) -> tuple[float, ...]:
        """Bottom, centre and top of every pit row [m]."""
        br = []
        for u, _ in self.rows(pair):
            br.extend((u - self.radius_m, u, u + self.radius_m))
        return tuple(br)

    def _lost_width(self, pair: GearPair, x):
        """Total face width (m) removed by pits at height ``x``."""
        x = np.asarray(x, dtype=float)
        r = self.radius_m
        lost = np.zeros(x.shape)
        for u, m in self.rows(pair):
            lost = lost + m * 2.0 * np.sqrt(np.clip(r * r - (x - u) ** 2, 0.0, None))
        return lost

    def section(self, pair: GearPair, x, h):
        """The healthy section less the pits' strips (``w`` wide, ``depth_m`` deep) at height ``x``:
        reduced areas, ``I`` about the shifted centroid (parallel-axis theorem)."""
        i_full, a_full, _ = super().section(pair, x, h)
        if self.count == 0:
            return i_full, a_full, a_full
        w = self._lost_width(pair, x)
        dl = self.depth_m
        a_pit = w * dl
        area = a_full - a_pit
        arm = h - dl / 2.0  # pit centroid from the centreline
        e = -a_pit * arm / area  # shifted centroid
        i_centre = i_full - (w * dl**3 / 12.0 + a_pit * arm**2)
        return i_centre - area * e**2, area, area

    def contact_width(self, pair: GearPair, d):
        """``L`` less the width the pits take at contact height ``d`` [m]."""
        return pair.face_width_m - self._lost_width(pair, d)


WEAR_DISTRIBUTIONS = ("uniform", "archard")


def archard_sliding_factor(pair: GearPair, pinion_roll_rad) -> np.ndarray:
    """Archard's wear per mesh at the pinion-flank point of roll ``phi1`` (relative, >= 0).

    Archard: wear depth = k_w p s, ``p`` the contact pressure and ``s`` the sliding distance.  A
    flank point in a contact band of half-width ``a`` slides ``s = 2a |v1 - v2| / v1`` against the
    mate (v the rolling speeds of the two surfaces), and ``p 2a = F / L``, so per mesh the depth is
    ``k_w (F / L) |v1 - v2| / v1`` (Flodin & Andersson 1997): the Hertz half-width cancels.  With
    ``rho1 = R_b1 phi1`` and ``rho2 = a sin(alpha) - rho1`` the distances of the contact point
    from the base-circle tangent points, ``v1 = w1 rho1``, ``v2 = w2 rho2`` and ``w2 = w1 z1 / z2``:
    ``|v1 - v2| / v1 = |1 - (z1 / z2) rho2 / rho1|``, zero at the pitch point.  Returned for a
    constant load ``F`` (the load sharing between pairs is left out: it adds steps at the single-
    contact limits that running-in smooths out)."""
    rho1 = pair.base_radius_pinion_m * np.asarray(pinion_roll_rad, dtype=float)
    rho2 = pair.line_of_action_length_m - rho1
    return np.abs(1.0 - (pair.teeth_pinion / pair.teeth_gear) * rho2 / rho1)


@dataclass(frozen=True)
class SurfaceWear(Fault):
    """Wear of every pinion tooth, at most ``d_h`` (``depth_m``) deep, on both flanks.

    Paper Eqs. (26)-(31); Table 1 default d_h = 0.2 mm (section 3.6 also plots 0.5 and 1 mm).
    Readings implemented (PHYSICS_FACTS sections 7.7, 7.8): ``d_h`` is the loss per flank, so the
    section half thickness is ``h - d_h``; the force angle is ``gamma = arctan(tan(alpha1) +
    d_h / R_b1)`` (Eq. 27 made dimensionless); the bending moment is that of the force at the worn
    contact point, ``D = cos(gamma) [(alpha1 + alpha2) sin(alpha1) + cos(alpha1) + (alpha2 - alpha)
    sin(alpha) - cos(alpha)] + sin(gamma) [d_h / R_b1 + sin(alpha1) - (alpha1 + alpha2) cos(alpha1)]``
    (Eq. 31); the shear coefficient is the healthy 1.2 (Eq. 30 prints 2.4, which belongs to the
    cracked half-section of Eq. 14).  The Hertzian stiffness is unchanged and the gear teeth are
    healthy.  Valid while ``d_h`` is below the tip half thickness (1.10 mm for the default pinion).

    ``distribution`` is how deep the wear is along the profile:

    * ``"uniform"`` (default, the paper's): ``d_h`` everywhere on the flank;
    * ``"archard"``: Archard's law with the sliding of the mesh (:func:`archard_sliding_factor`),
      ``d_h`` times the sliding factor over its largest value on the active profile: zero at the
      pitch point, deepest at the start of the pinion's active profile (its root side, where the
      pinion flank slides fastest against the gear; 9x the depth at its tip for the default
      pair).  The flank below the first contact point is not worn (no contact there), so the
      stiffness sections there keep their thickness; in the contact model the gap there holds
      the value of the first contact point (the wear step that forms at that point is not
      modelled).

    The depth at a section or contact height enters the section thickness, the contact point's
    half thickness and the force angle above (:meth:`wear_at_height`), and the contact model's
    gaps (:meth:`wear_at_roll`).
    """

    name: ClassVar[str] = "wear"
    all_teeth: ClassVar[bool] = True
    depth_m: float = 0.2e-3
    distribution: str = "uniform"

    def __post_init__(self) -> None:
        _check_number("SurfaceWear", "depth_m", self.depth_m, 0.0, math.inf, "m", hi_open=True)
        if self.distribution not in WEAR_DISTRIBUTIONS:
            raise ValueError(f"SurfaceWear.distribution = {self.distribution!r}: expected one of "
                             f"{', '.join(WEAR_DISTRIBUTIONS)}")

    @property
    def wear_m(self) -> float:
        """The largest wear depth (m), ``depth_m``."""
        return float(self.depth_m)

    def validate(self, pair: GearPair) -> None:
        """Refuse wear not thinner than the pinion's tip half thickness."""
        _check_number("SurfaceWear", "depth_m", self.depth_m, 0.0, pair.tip_half_thickness_m("pinion"),
                      "m", hi_open=True)

    def wear_at_roll(self, pair: GearPair, pinion_roll_rad) -> np.ndarray:
        """Wear depth (m) of the flank point of pinion roll angle ``phi1`` (clamped to the active
        profile)."""
        roll = np.clip(np.asarray(pinion_roll_rad, dtype=float), pair.roll_start_rad, pair.roll_end_rad)
        if self.distribution == "uniform" or self.depth_m == 0.0:
            return np.full(roll.shape, float(self.depth_m))
        ends = archard_sliding_factor(pair, np.array([pair.roll_start_rad, pair.roll_end_rad]))
        return self.depth_m * archard_sliding_factor(pair, roll) / float(ends.max())

    def first_contact_height_m(self, pair: GearPair) -> float:
        """Height above the base-circle line of the first contact point (start of the active
        profile), where the ``archard`` wear starts."""
        a2 = pair.half_base_angle_rad("pinion")
        return float(contact_height(pair.roll_start_rad - a2, a2, pair.base_radius_pinion_m))

    def height_breaks(self, pair: GearPair) -> tuple[float, ...]:
        """None for ``uniform`` wear; for ``archard`` the first contact point's height [m]."""
        if self.distribution == "uniform":
            return ()
        return (self.first_contact_height_m(pair),)

    def wear_at_height(self, pair: GearPair, x) -> np.ndarray:
        """Wear depth (m) of the flank at height ``x`` above the base-circle line (0 below the
        first contact point for ``archard``)."""
        x = np.asarray(x, dtype=float)
        if self.distribution == "uniform":
            return np.full(x.shape, float(self.depth_m))
        a2, rb = pair.half_base_angle_rad("pinion"), pair.base_radius_pinion_m
        roll = np.linspace(pair.roll_start_rad, pair.roll_end_rad, 2049)
        heights = contact_height(roll - a2, a2, rb)  # increasing along the roll
        w = np.interp(x, heights, self.wear_at_roll(pair, roll))
        return np.where(x < heights[0], 0.0, w)


_CLASSES: dict[str, type[Fault]] = {
    "healthy": Healthy,
    "broken": BrokenTooth,
    "crack": RootCrack,
    "chipped": ChippedTooth,
    "pitting": Pitting,
    "wear": SurfaceWear,
}


def make_fault(name: str, *, pair: GearPair | None = None, **params) -> Fault:
    """Build a fault by name with the paper's defaults, overridden by ``params``.

    ``pair`` (default :class:`GearPair()`) is the geometry the severity is checked against.
    Unknown names or parameters and non-physical severities raise ``ValueError``.
    """
    if isinstance(name, Fault):
        if params:
            raise ValueError(f"make_fault: parameters {sorted(params)} given with a Fault instance")
        fault = name
    else:
        if name not in _CLASSES:
            raise ValueError(f"unknown fault {name!r}: expected one of {', '.join(FAULT_NAMES)}")
        cls = _CLASSES[name]
        allowed = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(params) - set(allowed))
        if unknown:
            raise ValueError(f"fault {name!r} has no parameter {', '.join(map(repr, unknown))}: "
                             f"expected one of {allowed if allowed else '(none)'}")
        fault = cls(**params)
    fault.validate(pair if pair is not None else GearPair())
    return fault
