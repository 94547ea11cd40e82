"""Static transmission error of the contact model: over a revolution, a fault's change of it, and
the band of the flank that carries load.

The static TE is the mesh deflection ``delta`` of the quasi-static equilibrium
(:meth:`~.model.ContactModel.static_deflection`) at a pinion angle: the potential-energy
stiffness of the pairs in contact, their gaps (tip relief, faults, manufacturing deviations) and
the bearings, without dynamics.  A fault that leaves it unchanged at a load leaves the loaded
geometry of that load unchanged: no vibration sensor can see it there.

* :func:`static_te_m` - the static TE at given pinion angles;
* :func:`revolution_angles_rad` - ``n`` equally spaced pinion angles over one revolution;
* :func:`engagement_angles_rad` - those of them at which pinion tooth 0 can be in contact;
* :func:`static_te_change_m` - the largest ``|TE_fault - TE_healthy|`` over those angles;
* :func:`loaded_band_m` - the lowest and highest contact height (above the pinion's base-circle
  line, the paper's cantilever coordinate) at which pinion tooth 0 carries load;
* :data:`SOLVER_TOLERANCE_M` - the absolute tolerance of one static solve.
"""

from __future__ import annotations

import math

import numpy as np

from ..mesh.geometry import GearPair, contact_height
from .model import ContactModel

__all__ = ["SOLVER_TOLERANCE_M", "engagement_angles_rad", "loaded_band_m", "revolution_angles_rad",
           "static_te_change_m", "static_te_m"]

#: absolute tolerance of one static deflection: the outer root's ``xtol`` (1e-18 m) plus its
#: ``rtol`` (1e-14) on a deflection of at most 10 mm (the solver's search range), rounded up
SOLVER_TOLERANCE_M = 1e-16


def revolution_angles_rad(n: int = 190) -> np.ndarray:
    """``n`` pinion angles ``2 pi k / n``, ``k = 0 .. n - 1`` (190: 10 per mesh period of the
    default 19-tooth pinion).

    Examples
    --------
    >>> revolution_angles_rad(4).round(4).tolist()
    [0.0, 1.5708, 3.1416, 4.7124]
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n = {n!r}: expected an integer >= 1 (angles per revolution)")
    return 2.0 * math.pi * np.arange(int(n)) / int(n)


def engagement_angles_rad(cm: ContactModel, n: int = 190) -> np.ndarray:
    """The angles of :func:`revolution_angles_rad` ``(n)`` at which pinion tooth 0 lies within
    its tables (its engagement and the extended contact either side): the only angles at which a
    fault of tooth 0 can change the static TE."""
    theta = revolution_angles_rad(n)
    tb = cm.tables
    psi = np.mod(theta - tb.psi0, 2.0 * math.pi) + tb.psi0
    return theta[psi < tb.psi_end]


def static_te_m(cm: ContactModel, load_nm: float, angles_rad) -> np.ndarray:
    """Static TE (m along the line of action) of ``cm`` at pinion torque ``load_nm`` [N m] and
    each pinion angle of ``angles_rad``."""
    return np.array([cm.static_deflection(float(t), float(load_nm)) for t in np.atleast_1d(angles_rad)])


def static_te_change_m(faulty: ContactModel, healthy: ContactModel, load_nm: float,
                       angles_rad) -> float:
    """``max |TE_faulty - TE_healthy|`` [m] over ``angles_rad`` at ``load_nm`` [N m]: 0 when
    the fault never changes the loaded geometry at that load (up to :data:`SOLVER_TOLERANCE_M`)."""
    return float(np.max(np.abs(static_te_m(faulty, load_nm, angles_rad)
                               - static_te_m(healthy, load_nm, angles_rad))))


def loaded_band_m(cm: ContactModel, pair: GearPair, load_nm: float, n: int = 400) -> tuple[float, float]:
    """``(lowest, highest)`` contact height [m] above the pinion's base-circle line at which
    pinion tooth 0 carries load at ``load_nm`` [N m], over ``n`` pinion angles across its
    engagement (the extended contact before and after it included).

    The height of a contact at pinion roll angle ``phi`` is the paper's ``x(-alpha_1)`` with
    ``alpha_1 = phi - alpha_2`` (:func:`~gearnet.physics.mesh.geometry.contact_height`); a chip
    or pits outside this band take no load at that load, so they do not change the loaded
    geometry there.
    """
    tb = cm.tables
    rb, a2 = pair.base_radius_pinion_m, pair.half_base_angle_rad("pinion")
    rolls = []
    for theta in np.linspace(tb.psi0, tb.psi_end, int(n)):
        pr = cm.static_pairs(float(theta), float(load_nm))
        if pr.d[0] > 0.0 and pr.k[0] > 0.0:
            rolls.append(pair.roll_start_rad + float(np.clip(pr.psi1[0], 0.0, tb.span_rad)))
    if not rolls:
        raise ValueError(f"loaded_band_m: pinion tooth 0 carries no load at load_nm = {load_nm:g} N m")
    h = contact_height(np.array([min(rolls), max(rolls)]) - a2, a2, rb)
    return float(h[0]), float(h[1])
