"""Geometry of extended (corner) contact of the one-way contact model
(:mod:`gearnet.physics.contact.model`): the sharp-corner gaps along the line of action outside the
nominal zone (CONTACT_FACTS section 1)."""

from __future__ import annotations

import math

import numpy as np

from ..mesh.geometry import GearPair

__all__ = ["corner_gaps_m"]


def _beta(q: np.ndarray, centre: np.ndarray, rb: float) -> np.ndarray:
    """Involute-family parameter of points ``q [..., 2]``: polar angle + inv(arccos(rb/|q|))."""
    v = q - centre
    r = np.hypot(v[..., 0], v[..., 1])
    a = np.arccos(np.clip(rb / r, -1.0, 1.0))
    return np.arctan2(v[..., 1], v[..., 0]) + np.tan(a) - a


def _rotate(q: np.ndarray, centre: np.ndarray, angle) -> np.ndarray:
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    v = q - centre
    return centre + np.stack([c * v[0] - s * v[1], s * v[0] + c * v[1]], axis=-1)


def corner_gaps_m(pair: GearPair, before_rad, after_rad, tip_radius_pinion_m: float | None = None):
    """Sharp-corner gaps (m) along the line of action outside the nominal zone.

    ``before_rad`` (>= 0): pinion rotation before the nominal start; the gear tip corner C meets
    the pinion flank, ``g = R_b1 [beta1(C) - beta1(A) - psi]`` with A = gear tip circle on the
    line of action and C = A turned about O2 by the gear angle that matches ``psi = -before``.
    ``after_rad`` (>= 0): pinion rotation after the end of contact; the pinion tip corner
    (radius ``tip_radius_pinion_m``, default the full tip) meets the gear flank, the same formula
    in the gear's involute family with ``R_b2``.  Returns ``(g_before, g_after)``.
    Reproduces CONTACT_FACTS section 1 (0.84 / 12.36 / 126.5 µm at 0.25 / 1 / 3.36 deg before,
    0.33 / 5.32 / 62.9 µm after; tests/test_contact.py).
    """
    a, alpha = pair.center_distance_m, pair.pressure_angle_rad
    rb1, rb2 = pair.base_radius_pinion_m, pair.base_radius_gear_m
    ratio = rb1 / rb2
    o1, o2 = np.zeros(2), np.array([a, 0.0])
    t1 = rb1 * np.array([math.cos(alpha), -math.sin(alpha)])  # pinion turns counter-clockwise
    lo = np.array([math.sin(alpha), math.cos(alpha)])  # line-of-action direction
    pt_a = t1 + rb1 * pair.roll_start_rad * lo
    ra1 = pair.tip_radius_pinion_m if tip_radius_pinion_m is None else float(tip_radius_pinion_m)
    pt_e = t1 + math.sqrt(ra1 * ra1 - rb1 * rb1) * lo
    psi_b = -np.asarray(before_rad, dtype=float)
    c = _rotate(pt_a, o2, -ratio * psi_b)
    g_before = rb1 * (_wrap(_beta(c, o1, rb1) - _beta(pt_a, o1, rb1)) - psi_b)
    da = np.asarray(after_rad, dtype=float)
    e1 = _rotate(pt_e, o1, da)
    # seen from O2 the mesh lies at a polar angle near pi: a corner that crosses the line of
    # centres (a tooth broken low) would jump by 2 pi (2 pi R_b2 = 453 mm of "gap") without the wrap
    g_after = rb2 * (_wrap(_beta(e1, o2, rb2) - _beta(pt_e, o2, rb2)) + ratio * da)
    return g_before, g_after


def _wrap(angle):
    """Angle difference (rad) into [-pi, pi): the involute parameter is defined modulo 2 pi."""
    return np.mod(np.asarray(angle) + math.pi, 2.0 * math.pi) - math.pi
