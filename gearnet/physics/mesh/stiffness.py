"""Time-varying mesh stiffness k_t of a spur pair by the potential-energy method.

Per tooth pair (paper Eqs. 1-5)::

    1/k_pair = 1/k_h + sum over pinion and gear (1/k_b + 1/k_s + 1/k_a [+ 1/k_f])

with the Hertzian stiffness ``k_h = pi E L_c / (4 (1 - nu^2))`` (Eq. 1) and, for each tooth, the
cantilever integrals over its sections from the contact point (``alpha = -alpha1``) to the base
circle (``alpha = alpha2``)::

    1/k_b = int M^2 / (E I) dx,  1/k_s = int 1.2 cos^2(beta) / (G A_s) dx,  1/k_a = int sin^2(beta) / (E A_a) dx

where ``dx = R_b (alpha2 - alpha) cos(alpha) dalpha``, ``M = cos(beta) (d - x) - sin(beta) h_1`` is
the bending moment per unit contact force at the section of height ``x`` (``d``, ``h_1``: height and
half thickness of the contact point, ``beta`` the force angle, ``alpha1`` for an unworn tooth) and
``G = E / (2 (1 + nu))``.  For a healthy rectangular section ``I = 2 h^3 L / 3`` and ``A = 2 h L``
this is exactly the paper's Eqs. (2)-(4); the faults only change ``I``, ``A``, ``L_c``, ``h`` or
``beta`` (see :mod:`gearnet.physics.mesh.faults`).  The integrals are evaluated with fixed
Gauss-Legendre rules (``scipy.special.roots_legendre``), vectorised over all contact positions, on
sub-intervals split wherever a fault makes the section properties jump.

Optional (``foundation=True``, not in the paper): Sainsot et al. (2004) fillet-foundation
compliance of each tooth's rim::

    1/k_f = cos^2(beta) / (E L) [L* (u_f/S_f)^2 + M* (u_f/S_f) + P* (1 + Q* tan^2(beta))]

Total mesh stiffness (Eq. 6): the sum of the pair stiffnesses of all pairs in contact.  Pinion
angle convention: ``theta1 = 0`` is the instant the faulty pinion tooth (tooth 0) enters mesh;
tooth ``j`` enters at ``theta1 = j * 2 pi / z1`` and stays in contact for ``eps * 2 pi / z1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.special import roots_legendre

from .faults import Fault, Healthy, make_fault
from .geometry import (
    GearPair,
    alpha_at_height,
    contact_half_thickness,
    contact_height,
    section_half_thickness,
    section_height,
)

__all__ = [
    "MeshStiffness",
    "ToothPairStiffness",
    "mesh_stiffness",
    "tooth_pair_stiffness",
    "engagement_angles",
    "GAUSS_POINTS",
    "SAINSOT_COEFFICIENTS",
]

#: Gauss-Legendre points per integration sub-interval (integrands are smooth inside each; the
#: pit-edge square roots and the thin worn tip converge slower, so pitted and worn teeth get
#: ``4 * GAUSS_POINTS``).
GAUSS_POINTS = 24

#: Sainsot, Velex & Duverger (2004) Table: rows L*, M*, P*, Q*; columns A_i ... F_i of
#: ``X* = A/theta_f^2 + B h_f^2 + C h_f/theta_f + D/theta_f + E h_f + F``.
SAINSOT_COEFFICIENTS = np.array([
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],
    [-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904],
])

_HEALTHY = Healthy()


@lru_cache(maxsize=8)
def _legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    t, w = roots_legendre(n)
    return t, w


def _gauss_grid(lo: np.ndarray, hi: float, breaks: np.ndarray, n: int):
    """Nodes and weights of a composite Gauss rule on ``[lo_p, hi]`` split at ``breaks``.

    Returns ``alpha`` and ``weight`` of shape ``(P, S, n)``; sub-intervals of zero length (a break
    outside ``[lo_p, hi]``) get zero weight.
    """
    lo = np.asarray(lo, dtype=float)
    cuts = np.clip(np.asarray(breaks, dtype=float)[None, :], lo[:, None], hi)
    edges = np.concatenate([lo[:, None], np.sort(cuts, axis=1), np.full((lo.size, 1), hi)], axis=1)
    a, b = edges[:, :-1], edges[:, 1:]
    t, w = _legendre(n)
    half = 0.5 * (b - a)
    alpha = (0.5 * (a + b))[..., None] + half[..., None] * t
    weight = half[..., None] * w
    return alpha, weight


@dataclass(frozen=True)
class ToothPairStiffness:
    """Stiffness components (N/m) of one tooth pair at each contact position (arrays ``(P,)``)."""

    pinion_roll_rad: np.ndarray
    k_h: np.ndarray
    k_b_pinion: np.ndarray
    k_s_pinion: np.ndarray
    k_a_pinion: np.ndarray
    k_f_pinion: np.ndarray  # inf without the foundation term
    k_b_gear: np.ndarray
    k_s_gear: np.ndarray
    k_a_gear: np.ndarray
    k_f_gear: np.ndarray
    k_pair: np.ndarray


def _tooth(pair: GearPair, which: str, alpha1: np.ndarray, fault: Fault, foundation: bool):
    """Compliances (m/N) 1/k_b, 1/k_s, 1/k_a, 1/k_f of one tooth at contact angles ``alpha1``."""
    rb = pair.base_radius_m(which)
    a2 = pair.half_base_angle_rad(which)
    E, nu, L = pair.youngs_modulus_pa, pair.poisson_ratio, pair.face_width_m
    G = E / (2.0 * (1.0 + nu))
    worn = fault.wear_m > 0.0
    a_tip = -(pair.tip_roll_rad(which) - a2)

    breaks = np.array([alpha_at_height(hgt, a2, rb, a_tip) for hgt in fault.height_breaks(pair)])
    n = GAUSS_POINTS * (4 if breaks.size > 1 or worn else 1)
    alpha, weight = _gauss_grid(-alpha1, a2, breaks, n)

    x = section_height(alpha, a2, rb)
    h = section_half_thickness(alpha, a2, rb) - (fault.wear_at_height(pair, x) if worn else 0.0)
    jac = rb * (a2 - alpha) * np.cos(alpha)
    i_sec, a_shear, a_axial = fault.section(pair, x, h)

    d0 = contact_height(alpha1, a2, rb)
    d = d0[:, None, None]
    wear = fault.wear_at_height(pair, d0) if worn else 0.0  # at the contact point
    h1 = contact_half_thickness(alpha1, a2, rb) - wear
    beta = np.arctan(np.tan(alpha1) + wear / rb) if worn else alpha1
    cb, sb = np.cos(beta), np.sin(beta)
    moment = cb[:, None, None] * (d - x) - (sb * h1)[:, None, None]

    wj = weight * jac
    c_b = np.sum(wj * moment**2 / (E * i_sec), axis=(1, 2))
    c_s = np.sum(wj / (G * a_shear), axis=(1, 2)) * 1.2 * cb**2
    c_a = np.sum(wj / (E * a_axial), axis=(1, 2)) * sb**2

    if foundation:
        rf = pair.root_radius_m(which)
        theta_f = pair.root_half_angle_rad(which)
        s_f = 2.0 * rf * theta_f - 2.0 * (float(fault.wear_at_height(pair, 0.0)) if worn else 0.0)
        h_f = rf / pair.bore_radius_m(which)
        terms = np.array([1.0 / theta_f**2, h_f**2, h_f / theta_f, 1.0 / theta_f, h_f, 1.0])
        l_s, m_s, p_s, q_s = SAINSOT_COEFFICIENTS @ terms
        y_c = rb * math.cos(a2) + d[:, 0, 0] - h1 * np.tan(beta)  # force line meets the centreline
        ratio = (y_c - rf) / s_f
        c_f = cb**2 / (E * L) * (l_s * ratio**2 + m_s * ratio + p_s * (1.0 + q_s * np.tan(beta) ** 2))
    else:
        c_f = np.zeros_like(c_b)
    return c_b, c_s, c_a, c_f


def tooth_pair_stiffness(fault: Fault | str = "healthy", pair: GearPair | None = None,
                         pinion_roll_rad=None, foundation: bool = False,
                         loaded_width: bool = False) -> ToothPairStiffness:
    """Stiffness components of one pinion-tooth / gear-tooth pair at given contact positions.

    ``pinion_roll_rad`` is the involute roll angle of the contact point on the pinion (between
    ``pair.roll_start_rad`` and ``pair.roll_end_rad``; default: 201 points over the engagement).
    The fault applies to the pinion tooth; the gear tooth is healthy.  A broken tooth has no
    stiffness (all components 0).

    ``loaded_width`` (the contact model's reading of a fault that removes contact width, a chip
    or pits): the face width the fault takes from the contact line (``contact_width`` < L) carries
    no load, so, as for a tooth that has lost part of its face width (every potential-energy term
    is proportional to the width the load spans), the tooth-body compliances of *both* teeth
    (bending, shear, axial, foundation) are those of the loaded width: each is multiplied by
    ``L / contact_width``.  The Hertzian term uses ``contact_width`` already.  A chip (whose
    sections are healthy) then gives exactly ``k = (L_c / L) k_healthy``.  Off (the paper's
    model), only the Hertzian term sees the lost width.
    """
    pair = GearPair() if pair is None else pair
    fault = make_fault(fault, pair=pair) if isinstance(fault, str) else fault
    fault.validate(pair)
    if pinion_roll_rad is None:
        pinion_roll_rad = np.linspace(pair.roll_start_rad, pair.roll_end_rad, 201)
    phi1 = np.atleast_1d(np.asarray(pinion_roll_rad, dtype=float))
    tol = 1e-12
    if np.any(phi1 < pair.roll_start_rad - tol) or np.any(phi1 > pair.roll_end_rad + tol):
        raise ValueError(f"pinion_roll_rad: expected values in [{pair.roll_start_rad:.6g}, "
                         f"{pair.roll_end_rad:.6g}] rad (the engagement), got "
                         f"[{phi1.min():.6g}, {phi1.max():.6g}]")
    if fault.missing:
        z = np.zeros_like(phi1)
        return ToothPairStiffness(phi1, z, z, z, z, z, z, z, z, z, z)
    a1_p = phi1 - pair.half_base_angle_rad("pinion")
    a1_g = pair.gear_roll_rad(phi1) - pair.half_base_angle_rad("gear")
    E, nu = pair.youngs_modulus_pa, pair.poisson_ratio
    d_p = contact_height(a1_p, pair.half_base_angle_rad("pinion"), pair.base_radius_pinion_m)
    width = fault.contact_width(pair, d_p)
    c_h = 4.0 * (1.0 - nu**2) / (math.pi * E * width)
    cp = _tooth(pair, "pinion", a1_p, fault, foundation)
    cg = _tooth(pair, "gear", a1_g, _HEALTHY, foundation)
    if loaded_width:
        share = pair.face_width_m / width
        cp, cg = tuple(c * share for c in cp), tuple(c * share for c in cg)
    total = c_h + sum(cp) + sum(cg)
    with np.errstate(divide="ignore"):
        inv = [1.0 / c for c in (c_h, *cp[:3], cp[3], *cg[:3], cg[3])]
    k_pair = getattr(fault, "pair_stiffness_factor", 1.0) / total
    end = getattr(fault, "contact_end_roll_rad", None)
    if end is not None:  # a tooth broken from the tip: no contact beyond the reduced tip circle
        k_pair = np.where(phi1 <= end(pair), k_pair, 0.0)
    return ToothPairStiffness(phi1, inv[0], inv[1], inv[2], inv[3], inv[4], inv[5], inv[6], inv[7],
                              inv[8], k_pair)


def engagement_angles(pair: GearPair, points_per_rev: int) -> tuple[np.ndarray, np.ndarray]:
    """Where each pinion tooth is in mesh on the grid ``theta_k = 2 pi k / N``.

    Returns ``(numerators, in_contact)`` of shape ``(z1, N)``: tooth ``j``'s engagement angle is
    ``2 pi * numerators[j, k] / (N z1)`` (integer arithmetic, so equal positions are bit-equal);
    ``in_contact`` marks those below the engagement span ``eps * 2 pi / z1``.
    """
    z, n = pair.teeth_pinion, points_per_rev
    k = np.arange(n, dtype=np.int64)
    num = (k[None, :] * z - np.arange(z, dtype=np.int64)[:, None] * n) % (n * z)
    psi = num * (2.0 * math.pi / (n * z))
    return num, psi < pair.engagement_span_rad


@dataclass(frozen=True)
class MeshStiffness:
    """Total mesh stiffness over one pinion revolution.

    ``angle_rad[k] = 2 pi k / N`` is the pinion rotation angle, 0 when the faulty tooth (tooth 0)
    enters mesh; ``k_n_per_m`` is k_t (N/m), periodic over 2 pi; ``pairs_in_contact`` counts the
    tooth pairs geometrically in mesh (including a broken tooth's).  Arrays are read-only.
    """

    angle_rad: np.ndarray
    k_n_per_m: np.ndarray
    pairs_in_contact: np.ndarray
    fault: Fault
    pair: GearPair
    foundation: bool
    summary: dict = field(default_factory=dict)

    def stats(self) -> dict[str, float]:
        """``{"min", "mean", "max"}`` of k_t in N/m."""
        k = self.k_n_per_m
        return {"min": float(k.min()), "mean": float(k.mean()), "max": float(k.max())}


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@lru_cache(maxsize=32)
def _tooth_table(fault: Fault, pair: GearPair, points_per_rev: int, foundation: bool):
    """Pair stiffness of one tooth at every distinct engagement position on the grid."""
    num, contact = engagement_angles(pair, points_per_rev)
    unique = np.unique(num[contact])
    phi = pair.roll_start_rad + unique * (2.0 * math.pi / (points_per_rev * pair.teeth_pinion))
    phi = np.minimum(phi, pair.roll_end_rad)
    return unique, tooth_pair_stiffness(fault, pair, phi, foundation).k_pair


@lru_cache(maxsize=64)
def _mesh_cached(fault: Fault, pair: GearPair, points_per_rev: int, foundation: bool) -> MeshStiffness:
    num, contact = engagement_angles(pair, points_per_rev)
    unique, k_healthy = _tooth_table(_HEALTHY, pair, points_per_rev, foundation)
    idx = np.searchsorted(unique, num)
    idx = np.where(contact, idx, 0)
    per_tooth = np.where(contact, k_healthy[idx], 0.0)
    if fault.all_teeth:
        _, k_fault = _tooth_table(fault, pair, points_per_rev, foundation)
        per_tooth = np.where(contact, k_fault[idx], 0.0)
    elif fault.missing:
        per_tooth[0] = 0.0
    elif not isinstance(fault, Healthy):
        mine = contact[0]
        phi = pair.roll_start_rad + num[0, mine] * (2.0 * math.pi / (points_per_rev * pair.teeth_pinion))
        phi = np.minimum(phi, pair.roll_end_rad)
        per_tooth[0, mine] = tooth_pair_stiffness(fault, pair, phi, foundation).k_pair
    k_t = per_tooth.sum(axis=0)
    angle = np.arange(points_per_rev) * (2.0 * math.pi / points_per_rev)
    return MeshStiffness(_readonly(angle), _readonly(k_t), _readonly(contact.sum(axis=0)),
                         fault, pair, foundation)


def mesh_stiffness(fault_or_name: Fault | str = "healthy", pair: GearPair | None = None,
                   points_per_rev: int = 3600, foundation: bool = False) -> MeshStiffness:
    """Total mesh stiffness k_t (N/m) over one pinion revolution on a uniform angle grid.

    ``fault_or_name``: a fault dataclass or one of :data:`FAULT_NAMES` (paper defaults).
    ``points_per_rev``: grid size N (``angle_rad = 2 pi k / N``).  ``foundation``: add the Sainsot
    fillet-foundation compliance (off by default, as in the paper).  Results are cached by
    ``(fault, pair, points_per_rev, foundation)``; the returned arrays are read-only.
    """
    pair = GearPair() if pair is None else pair
    if not isinstance(pair, GearPair):
        raise ValueError(f"pair = {pair!r}: expected a GearPair")
    if isinstance(fault_or_name, str):
        fault = make_fault(fault_or_name, pair=pair)
    elif isinstance(fault_or_name, Fault):
        fault = fault_or_name
        fault.validate(pair)
    else:
        raise ValueError(f"fault_or_name = {fault_or_name!r}: expected a fault name or a Fault")
    if (isinstance(points_per_rev, bool) or not isinstance(points_per_rev, (int, np.integer))
            or points_per_rev < pair.teeth_pinion):
        raise ValueError(f"points_per_rev = {points_per_rev!r}: expected an integer >= "
                         f"{pair.teeth_pinion} (the pinion's tooth count)")
    if not isinstance(foundation, (bool, np.bool_)):
        raise ValueError(f"foundation = {foundation!r}: expected True or False")
    return _mesh_cached(fault, pair, int(points_per_rev), bool(foundation))
