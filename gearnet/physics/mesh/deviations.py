"""Manufacturing deviations of real gears after ISO 1328-1, drawn once per physical gear.

A gear of accuracy grade Q is one whose measured deviations lie within the grade-Q tolerances of
ISO 1328-1:1995 (pitch, profile) and ISO 1328-2:1997 (radial runout).  The tolerances are the
standard's grade-5 formulas (m, d in mm, each the geometric mean of its standard interval), times
sqrt(2) per grade (CONTACT_FACTS section 5)::

    f_pt = 0.3 (m + 0.4 sqrt(d)) + 4        single pitch deviation
    F_p  = 0.3 m + 1.25 sqrt(d) + 7         total cumulative pitch deviation
    F_r  = 0.8 F_p                          radial runout
    f_fa = 2.5 sqrt(m) + 0.17 sqrt(d) + 0.5 profile form deviation
    f_Ha = 2 sqrt(m) + 0.14 sqrt(d) + 0.5   profile slope deviation

The standard rounds its tabulated values (to 0.5 µm below 10 µm, to 1 µm above); these are the
unrounded formulas (within 0.5 µm of the tables).

**What a physical gear gets** (:func:`draw_member_deviations`, one call per gear, from one
``numpy.random.Generator``), every value along the line of action (LOA), in metres, positive where
material is missing from the loaded flank (the pair's gap grows, the transmission error rises):

* per tooth i, the single pitch deviation ``f_pt,i`` (pitch measured on the reference circle,
  times ``cos(alpha)`` along the LOA): drawn from a normal distribution of standard deviation
  ``f_pt / 4`` truncated at ``+-f_pt`` (a capable process, Cp = 4/3 = :data:`CAPABILITY`, the
  usual minimum required of a production process: 99.994 % of the teeth inside the tolerance,
  and none outside), then closed (their mean removed: the pitches of a whole gear add
  up to a revolution) and, if the closure pushed one over ``f_pt`` or the cumulative pitch range
  over ``F_p``, scaled down to fit.  The tooth's position deviation is the running sum
  (cumulative pitch deviation) less its mean (a common rotation of all teeth is no deviation);
* the profile slope deviation, **systematic per gear plus scatter per tooth**: the gear's slope
  ``S`` is normal with sd ``s f_Ha / 4`` truncated at ``+-s f_Ha`` (``s`` the systematic share,
  :data:`SYSTEMATIC_SHARE`, ``data.profile_systematic_share``), and each tooth adds its own
  scatter, sd ``(1 - s) f_Ha / 4`` truncated at ``+-(1 - s) f_Ha``, so that every tooth stays
  within ``+-f_Ha``.  A tooth's slope adds ``f_Ha,i (x - 1/2)`` at the profile position ``x``
  (0 at the start of the active profile, 1 at its end), i.e. a straight mean profile line
  tilted by ``f_Ha,i`` over the active profile.  (ISO counts the slope positive when material is
  *added* toward the tip: our positive value is the ISO negative one; the distribution is
  symmetric);
* the profile form deviation, likewise a shape per gear plus one per tooth: each is a random
  smooth shape ``sum_n c_n P_n(2x - 1)`` over the Legendre polynomials of degree 2 to 4
  (orthogonal to the mean profile line, as ISO's form deviation is the profile less its mean
  line) with ``c_n`` standard normal, scaled to the peak-to-valley amplitude ``|N(0, t / 4)|``
  truncated at ``t``, with ``t = s f_fa`` for the gear's shape and ``(1 - s) f_fa`` for a tooth's,
  so that a tooth's form stays within ``f_fa``.  Why systematic: the slope and form of a ground
  or hobbed flank are set by the machine and the tool (the generating motion, the tool's pressure
  angle and its form), the same on every tooth; what varies from tooth to tooth is smaller
  (ISO/TR 10064-1 on the origins of profile deviations; ISO 1328-1:2013 evaluates the slope as
  ``f_Halpha_m``, the mean over at least three teeth; both recalled, not re-read here).  No
  source at hand gives the share: 0.75 is this project's choice, a stated parameter;
* per gear, the runout: an eccentricity of amplitude ``|N(0, F_r / 8)|`` truncated at ``F_r / 2``
  (the radial runout reading of an eccentric gear is twice its eccentricity) at a phase U(0, 2 pi)
  from tooth 0; it enters the model as ``e sin(theta + phi)`` along the LOA.

``iso_grade = null`` is a perfect gear (no deviation at all, runout included).

* :func:`iso1328_tolerances` - the five tolerances of a gear at a grade.
* :class:`MemberDeviations` - one physical gear's deviations; :class:`UnitDeviations` - a pinion
  and a gear (one physical gearbox, a "unit" of the dataset).
* :func:`draw_member_deviations`, :func:`draw_unit_deviations` - the draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import GearPair

__all__ = ["ISO_GRADES", "SYSTEMATIC_SHARE", "CAPABILITY", "Iso1328Tolerances", "iso1328_tolerances",
           "MemberDeviations",
           "UnitDeviations", "draw_member_deviations", "draw_unit_deviations", "check_iso_grade"]

#: ISO 1328-1:1995 accuracy grades (0 finest, 12 coarsest)
ISO_GRADES = tuple(range(13))
_MODULE_EDGES_MM = (0.5, 2.0, 3.5, 6.0, 10.0, 16.0, 25.0, 40.0, 70.0)
_DIAMETER_EDGES_MM = (5.0, 20.0, 50.0, 125.0, 280.0, 560.0, 1000.0, 1600.0, 2500.0, 4000.0,
                      6000.0, 8000.0, 10000.0)
_FORM_DEGREES = (2, 3, 4)
#: process capability of the manufacturing: sd = tolerance / (3 Cp); 4/3 is the usual minimum a
#: gear maker's process must show (Cp >= 1.33), so 99.994 % of the values lie inside the grade
CAPABILITY = 4.0 / 3.0
#: share of the profile slope and form tolerances drawn once per gear (the rest per tooth):
#: ``data.profile_systematic_share`` (the module docstring says why)
SYSTEMATIC_SHARE = 0.75


def check_iso_grade(grade, key: str = "data.iso_grade") -> int | None:
    """``grade`` as an int of :data:`ISO_GRADES` (or None), else a one-line ``ValueError``."""
    if grade is None:
        return None
    ok = isinstance(grade, (int, np.integer)) and not isinstance(grade, bool)
    if not ok and isinstance(grade, float) and grade.is_integer():
        grade, ok = int(grade), True
    if not ok or not ISO_GRADES[0] <= grade <= ISO_GRADES[-1]:
        raise ValueError(f"{key} = {grade!r}: expected an ISO 1328-1 accuracy grade, an integer "
                         f"{ISO_GRADES[0]}..{ISO_GRADES[-1]} (0 finest), or null for perfect gears")
    return int(grade)


def _interval_mean(x_mm: float, edges, what: str) -> float:
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        if lo < x_mm <= hi:
            return math.sqrt(lo * hi)
    raise ValueError(f"ISO 1328: {what} {x_mm:g} mm outside the standard's range "
                     f"{edges[0]:g}..{edges[-1]:g} mm")


@dataclass(frozen=True)
class Iso1328Tolerances:
    """Tolerances (µm) of one gear at one grade (ISO 1328-1:1995, 1328-2:1997 Annex B)."""

    grade: int
    single_pitch_um: float
    total_pitch_um: float
    runout_um: float
    profile_form_um: float
    profile_slope_um: float


def iso1328_tolerances(module_m: float, diameter_m: float, grade: int,
                       key: str = "data.iso_grade") -> Iso1328Tolerances:
    """The tolerances of a gear of module ``module_m`` and reference diameter ``diameter_m`` at
    ``grade`` (formulas in the module docstring; CONTACT_FACTS section 5 for the values)."""
    grade = check_iso_grade(grade, key)
    if grade is None:
        raise ValueError(f"{key} = None: a tolerance needs a grade")
    m = _interval_mean(module_m * 1e3, _MODULE_EDGES_MM, "module")
    d = _interval_mean(diameter_m * 1e3, _DIAMETER_EDGES_MM, "reference diameter")
    scale = math.sqrt(2.0) ** (grade - 5)
    f_p = 0.3 * m + 1.25 * math.sqrt(d) + 7.0
    return Iso1328Tolerances(
        grade=grade,
        single_pitch_um=scale * (0.3 * (m + 0.4 * math.sqrt(d)) + 4.0),
        total_pitch_um=scale * f_p,
        runout_um=scale * 0.8 * f_p,
        profile_form_um=scale * (2.5 * math.sqrt(m) + 0.17 * math.sqrt(d) + 0.5),
        profile_slope_um=scale * (2.0 * math.sqrt(m) + 0.14 * math.sqrt(d) + 0.5),
    )


def _form_basis(x: np.ndarray) -> np.ndarray:
    """Legendre polynomials of degree 2, 3, 4 at ``t = 2x - 1``: ``[3, len(x)]``."""
    t = 2.0 * np.asarray(x, dtype=float) - 1.0
    return np.stack([np.polynomial.legendre.Legendre.basis(n)(t) for n in _FORM_DEGREES])


_FORM_GRID = np.linspace(0.0, 1.0, 401)
_FORM_GRID_BASIS = _form_basis(_FORM_GRID)


@dataclass(frozen=True, eq=False)
class MemberDeviations:
    """The deviations of one physical gear (all m along the LOA, + = material missing).

    ``pitch_m [z]``: single pitch deviation of tooth i (its pitch from tooth i-1), summing to 0;
    ``slope_m [z]``: profile slope (gap change from the start to the end of the active profile);
    ``form_m [z]``: profile form peak-to-valley; ``form_coef [z, 3]``: the shape's Legendre
    coefficients (degrees 2-4, scaled so that the shape's peak-to-valley is 1 on [0, 1]);
    ``runout_m``, ``runout_phase_rad``: the eccentricity and its phase from tooth 0.
    ``slope_m`` holds each tooth's whole slope (the gear's systematic slope
    ``systematic_slope_m`` plus the tooth's scatter); the form is the tooth's own shape
    (``form_m``, ``form_coef``) plus the gear's shape (``systematic_form_m``,
    ``systematic_form_coef [3]``), common to every tooth.
    """

    member: str
    pitch_m: np.ndarray
    slope_m: np.ndarray
    form_m: np.ndarray
    form_coef: np.ndarray
    runout_m: float
    runout_phase_rad: float
    grade: int | None = None
    systematic_slope_m: float = 0.0
    systematic_form_m: float = 0.0
    systematic_form_coef: np.ndarray | None = None

    @property
    def teeth(self) -> int:
        """The gear's tooth count (one deviation of each kind per tooth)."""
        return int(self.pitch_m.size)

    @property
    def position_m(self) -> np.ndarray:
        """Position deviation of each tooth's flank: the cumulative pitch deviation (running sum
        of ``pitch_m``) less its mean."""
        c = np.cumsum(self.pitch_m)
        return c - c.mean()

    def profile_m(self, x) -> np.ndarray:
        """Slope + form deviation ``[z, len(x)]`` at profile positions ``x`` (0 = start of the
        active profile, 1 = its end; clamped to [0, 1]: beyond the active profile, at the tip
        corner or below the first contact point, the deviation of the profile's end holds)."""
        xc = np.clip(np.atleast_1d(np.asarray(x, dtype=float)), 0.0, 1.0)
        basis = _form_basis(xc)
        out = self.slope_m[:, None] * (xc[None, :] - 0.5) + self.form_m[:, None] * (self.form_coef @ basis)
        if self.systematic_form_m and self.systematic_form_coef is not None:
            out = out + self.systematic_form_m * (self.systematic_form_coef @ basis)[None, :]
        return out

    def gap_m(self, x) -> np.ndarray:
        """The tooth's whole deviation ``[z, len(x)]``: position + slope + form."""
        return self.position_m[:, None] + self.profile_m(x)

    @classmethod
    def perfect(cls, member: str, teeth: int) -> MemberDeviations:
        """A gear of ``teeth`` teeth without deviations (``member``: ``"pinion"`` or ``"gear"``).

        Examples
        --------
        >>> d = MemberDeviations.perfect("pinion", 19)
        >>> d.teeth, d.is_perfect
        (19, True)
        """
        z = np.zeros(int(teeth))
        return cls(member, z, z.copy(), z.copy(), np.zeros((int(teeth), len(_FORM_DEGREES))), 0.0,
                   0.0, None)

    @property
    def is_perfect(self) -> bool:
        """Whether every pitch, slope and form deviation and the runout are 0."""
        return (self.runout_m == 0.0 and not self.pitch_m.any() and not self.slope_m.any()
                and not self.form_m.any() and not self.systematic_form_m)


@dataclass(frozen=True, eq=False)
class UnitDeviations:
    """One physical gearbox: its pinion's and its gear's deviations."""

    pinion: MemberDeviations
    gear: MemberDeviations

    @property
    def is_perfect(self) -> bool:
        """Whether both gears are perfect (the contact tables then need no row per tooth)."""
        return self.pinion.is_perfect and self.gear.is_perfect

    @classmethod
    def perfect(cls, pair: GearPair) -> UnitDeviations:
        """The gearbox of ``pair`` with perfect gears (``data.iso_grade=null``)."""
        return cls(MemberDeviations.perfect("pinion", pair.teeth_pinion),
                   MemberDeviations.perfect("gear", pair.teeth_gear))


def _truncated_normal(rng: np.random.Generator, tol: float, size: int) -> np.ndarray:
    """Normal(0, tol / (3 Cp)) truncated at +-tol (rejection: redraw what falls outside)."""
    lim = 3.0 * CAPABILITY
    x = rng.standard_normal(size)
    bad = np.abs(x) > lim
    while bad.any():
        x[bad] = rng.standard_normal(int(bad.sum()))
        bad = np.abs(x) > lim
    return tol / lim * x


def _form_shapes(rng: np.random.Generator, tol: float, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` form shapes: peak-to-valley amplitudes ``|N(0, tol / 4)|`` truncated at ``tol``
    and Legendre coefficients ``[count, 3]`` scaled to a peak-to-valley of 1 on [0, 1]."""
    form = np.abs(_truncated_normal(rng, tol, count))
    coef = rng.standard_normal((count, len(_FORM_DEGREES)))
    shape = coef @ _FORM_GRID_BASIS
    return form, coef / np.maximum(shape.max(axis=1) - shape.min(axis=1), 1e-300)[:, None]


def draw_member_deviations(pair: GearPair, member: str, grade: int | None,
                           rng: np.random.Generator, key: str = "data.iso_grade",
                           systematic_share: float = SYSTEMATIC_SHARE) -> MemberDeviations:
    """Draw the deviations of one ``member`` (``"pinion"`` or ``"gear"``) of ``pair`` at ISO
    1328 ``grade`` (None: a perfect gear) from ``rng`` (distributions in the module docstring;
    ``systematic_share`` of the profile slope and form tolerances is drawn once for the gear).
    The draw consumes ``rng`` in a fixed order, so one generator state gives one gear; the
    gear's systematic slope and form are :attr:`MemberDeviations.systematic_slope_m` and
    :attr:`MemberDeviations.systematic_form_m`."""
    z = pair.teeth(member)
    grade = check_iso_grade(grade, key)
    share = float(systematic_share)
    if not 0.0 <= share <= 1.0:
        raise ValueError(f"data.profile_systematic_share = {systematic_share!r}: expected a share in [0, 1]")
    if grade is None:
        return MemberDeviations.perfect(member, z)
    radius = pair.pitch_radius_pinion_m if member == "pinion" else pair.pitch_radius_gear_m
    tol = iso1328_tolerances(pair.module_m, 2.0 * radius, grade, key)
    cos_a = math.cos(pair.pressure_angle_rad)
    t_pt = tol.single_pitch_um * 1e-6 * cos_a
    t_p = tol.total_pitch_um * 1e-6 * cos_a
    pitch = _truncated_normal(rng, t_pt, z)
    pitch -= pitch.mean()
    cum = np.cumsum(pitch)
    scale = min(1.0, t_pt / max(np.abs(pitch).max(), 1e-300),
                t_p / max(float(cum.max() - cum.min()), 1e-300))
    pitch *= scale
    t_ha = tol.profile_slope_um * 1e-6
    t_fa = tol.profile_form_um * 1e-6
    sys_slope = float(_truncated_normal(rng, share * t_ha, 1)[0])
    slope = sys_slope + _truncated_normal(rng, (1.0 - share) * t_ha, z)
    sys_form, sys_coef = _form_shapes(rng, share * t_fa, 1)
    form, coef = _form_shapes(rng, (1.0 - share) * t_fa, z)
    runout = float(np.abs(_truncated_normal(rng, 0.5 * tol.runout_um * 1e-6, 1))[0])
    phase = float(rng.uniform(0.0, 2.0 * math.pi))
    return MemberDeviations(member, pitch, slope, form, coef, runout, phase, grade,
                            sys_slope, float(sys_form[0]), sys_coef[0])


def draw_unit_deviations(pair: GearPair, grade: int | None, rng: np.random.Generator,
                         key: str = "data.iso_grade", systematic_share: float = SYSTEMATIC_SHARE) -> UnitDeviations:
    """A pinion and a gear, drawn in that order from ``rng``."""
    return UnitDeviations(draw_member_deviations(pair, "pinion", grade, rng, key, systematic_share),
                          draw_member_deviations(pair, "gear", grade, rng, key, systematic_share))
