"""Tip relief designed for a load: the classic rule, with the pair's own deflection.

A tip relief is sized for the load a pair is designed to carry (its design load,
:func:`gearnet.physics.mesh.rating.rate_pair`), not for whatever load a test runs at:

* **amount** ``C_a = delta_1(T_design) + f_pe``: the single-pair deflection at the design load
  as this model computes it (:func:`single_pair_deflection_m`: the largest static TE of perfect,
  unrelieved gears over the single-contact zone) plus the base pitch deviation the gears are made
  to, ``f_pe = f_pt cos(alpha)`` of the coarser member at the ISO 1328 grade, so that a tooth
  that stands proud of its neighbour by that deviation still enters on the relieved flank, not
  on its corner (Walker 1938 and Sigg 1965 for the deflection, Niemann & Winter for the pitch
  term; recalled via J.D. Smith, *Gear Noise and Vibration*, not re-read);
* **length** as a fraction of the active profile: ``long`` relief runs from the tip to the
  highest (lowest) point of single-pair contact, ``(eps_a - 1) p_b`` of the path of contact, i.e.
  ``(eps_a - 1) / eps_a`` of the active profile; ``short`` relief is half of it.

:func:`design_tip_relief` gives both; ``configs/physics/default.yaml`` holds the values for the
default pair, and ``tests/test_relief.py`` checks that they equal the rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..dynamics.model import GearboxModel
from ..mesh.deviations import iso1328_tolerances
from ..mesh.faults import make_fault
from ..mesh.geometry import GearPair
from ..mesh.rating import rate_pair
from .model import ContactModel, ContactSettings, contact_tables
from .static import static_te_m

__all__ = ["RELIEF_LENGTHS", "TipReliefDesign", "base_pitch_deviation_m", "design_tip_relief",
           "relief_length_fraction", "single_pair_deflection_m"]

#: relief length kinds and their share of the long relief
RELIEF_LENGTHS = {"long": 1.0, "short": 0.5}


@dataclass(frozen=True)
class TipReliefDesign:
    """A tip relief designed by the rule of this module (µm, and a fraction of the profile)."""

    design_load_nm: float
    deflection_um: float
    base_pitch_um: float
    length: str
    length_fraction: float

    @property
    def amount_um(self) -> float:
        """``C_a = delta_1 + f_pe`` [µm]."""
        return self.deflection_um + self.base_pitch_um


def relief_length_fraction(pair: GearPair, length: str = "long") -> float:
    """``(eps_a - 1) / eps_a`` (``long``) or half of it (``short``): the relief's share of the
    active profile.

    Examples
    --------
    >>> round(relief_length_fraction(GearPair()), 4)
    0.3923
    """
    if length not in RELIEF_LENGTHS:
        raise ValueError(f"length = {length!r}: expected one of {', '.join(RELIEF_LENGTHS)}")
    eps = pair.contact_ratio
    if eps <= 1.0:
        raise ValueError(f"the pair's contact ratio is {eps:.4g}: a relief rule needs eps_a > 1")
    return RELIEF_LENGTHS[length] * (eps - 1.0) / eps


def base_pitch_deviation_m(pair: GearPair, grade: int) -> float:
    """``f_pe = f_pt cos(alpha)`` [m] of the coarser member of ``pair`` at ISO 1328 ``grade``."""
    f_pt = max(iso1328_tolerances(pair.module_m, 2.0 * r, grade).single_pitch_um
               for r in (pair.pitch_radius_pinion_m, pair.pitch_radius_gear_m))
    return f_pt * 1e-6 * math.cos(pair.pressure_angle_rad)


def single_pair_deflection_m(pair: GearPair, load_nm: float, model: GearboxModel | None = None,
                             n: int = 41) -> float:
    """The largest static TE [m] of perfect, unrelieved gears over the single-contact zone at
    pinion torque ``load_nm`` [N m]: pinion angles from ``(eps_a - 1)`` to 1 mesh period, where
    pinion tooth 0 carries the load alone (``n`` of them, ends excluded)."""
    model = GearboxModel(pair=pair) if model is None else model
    cm = ContactModel(model, contact_tables(make_fault("healthy"), pair, ContactSettings(tip_relief_kind="none")))
    period = 2.0 * math.pi / pair.teeth_pinion
    theta = np.linspace((pair.contact_ratio - 1.0) * period, period, int(n) + 2)[1:-1]
    return float(static_te_m(cm, load_nm, theta).max())


def design_tip_relief(pair: GearPair | None = None, design_load_nm: float | None = None,
                      grade: int = 6, length: str = "long") -> TipReliefDesign:
    """The relief of ``pair`` (default: the paper's 19/48) for ``design_load_nm`` [N m] (default:
    the pair's rated torque, :func:`~gearnet.physics.mesh.rating.rate_pair`) at ISO 1328
    ``grade``."""
    pair = GearPair() if pair is None else pair
    load = rate_pair(pair).rated_nm if design_load_nm is None else float(design_load_nm)
    if not (math.isfinite(load) and load > 0.0):
        raise ValueError(f"physics.design_load_nm = {design_load_nm!r}: expected a torque > 0 N m")
    return TipReliefDesign(load, single_pair_deflection_m(pair, load) * 1e6,
                           base_pitch_deviation_m(pair, grade) * 1e6, length,
                           relief_length_fraction(pair, length))
