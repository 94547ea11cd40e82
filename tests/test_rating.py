"""gearnet.physics.mesh.rating: ISO 6336-style stresses and the rating of the 19/48 pair, against
closed forms and the worked estimate of MONITORING_FACTS section 4 (computed there from the
standard's formulas by hand, independently of this code)."""

from __future__ import annotations

import math

import pytest

from gearnet.physics.mesh.geometry import GearPair
from gearnet.physics.mesh.rating import (
    DesignFactors,
    GearMaterial,
    contact_stress_pa,
    elasticity_factor,
    form_factors,
    rate_pair,
    root_stress_pa,
    single_pair_factor,
    zone_factor,
)

PAIR = GearPair()
NOMINAL = DesignFactors.nominal()


def test_closed_form_factors():
    a = math.radians(20.0)
    assert zone_factor(PAIR) == pytest.approx(math.sqrt(2.0 / (math.cos(a) * math.sin(a))), rel=1e-12)
    assert zone_factor(PAIR) == pytest.approx(2.495, abs=5e-4)
    # steel on steel: sqrt(E / (2 pi (1 - nu^2)))
    assert elasticity_factor(PAIR) == pytest.approx(math.sqrt(2.068e11 / (2 * math.pi * 0.91)), rel=1e-12)
    assert elasticity_factor(PAIR) / 1e3 == pytest.approx(190.2, abs=0.05)  # sqrt(MPa)
    assert single_pair_factor(PAIR) == pytest.approx(1.080, abs=5e-4)


def test_contact_stress_grows_as_the_root_of_the_torque():
    """MONITORING_FACTS section 2: sigma_H (pinion) = 98.7 sqrt(T1) MPa (327 MPa at 11 N m)."""
    assert contact_stress_pa(PAIR, 1.0, NOMINAL) / 1e6 == pytest.approx(98.7, abs=0.15)
    assert contact_stress_pa(PAIR, 11.0, NOMINAL) / 1e6 == pytest.approx(327.0, abs=0.5)
    assert contact_stress_pa(PAIR, 44.0, NOMINAL) == pytest.approx(2 * contact_stress_pa(PAIR, 11.0, NOMINAL),
                                                                   rel=1e-12)
    # the design factors scale it by sqrt(K_A K_v K_beta K_alpha)
    assert contact_stress_pa(PAIR, 1.0) == pytest.approx(contact_stress_pa(PAIR, 1.0, NOMINAL) * math.sqrt(1.155),
                                                          rel=1e-12)


def test_form_factors_and_root_stress_of_both_members():
    """MONITORING_FACTS section 1.2: Y_F, Y_S = 1.606, 1.807 (pinion) and 1.344, 2.018 (gear);
    sigma_F0 = 1.864 and 1.74 MPa per N m of T1."""
    y_f, y_s = form_factors(PAIR, "pinion")
    assert (y_f, y_s) == (pytest.approx(1.606, abs=1e-3), pytest.approx(1.807, abs=1e-3))
    y_f, y_s = form_factors(PAIR, "gear")
    assert (y_f, y_s) == (pytest.approx(1.344, abs=1e-3), pytest.approx(2.018, abs=1e-3))
    assert root_stress_pa(PAIR, 1.0, NOMINAL) / 1e6 == pytest.approx(1.864, abs=2e-3)
    assert root_stress_pa(PAIR, 1.0, NOMINAL, "gear") / 1e6 == pytest.approx(1.74, abs=5e-3)
    assert root_stress_pa(PAIR, 50.0, NOMINAL) == pytest.approx(50 * root_stress_pa(PAIR, 1.0, NOMINAL), rel=1e-12)


@pytest.mark.parametrize("factors, material, contact, bending", [
    (NOMINAL, GearMaterial(1500e6, 430e6), 231, 461),
    (DesignFactors(), GearMaterial(1500e6, 430e6), 139, 285),
    (NOMINAL, GearMaterial(1300e6, 500e6), 174, 536),
    (DesignFactors(), GearMaterial(1300e6, 500e6), 105, 332),
])
def test_ratings_of_the_worked_estimate(factors, material, contact, bending):
    """MONITORING_FACTS section 4: the pair is contact-limited; (a) nominal, (b) design."""
    r = rate_pair(PAIR, material, factors)
    assert r.contact_nm == pytest.approx(contact, abs=1.0)
    assert r.bending_pinion_nm == pytest.approx(bending, abs=1.0)
    assert r.limit == "contact" and r.rated_nm == r.contact_nm
    assert r.bending_gear_nm > r.bending_pinion_nm  # the pinion governs bending


def test_bad_factors_and_limits_are_named():
    with pytest.raises(ValueError,
                       match=r"physics\.rating\.dynamic = 0\.9: expected a finite number >= 1 "
                             r"\(a load or safety factor\)"):
        DesignFactors(dynamic=0.9)
    with pytest.raises(ValueError,
                       match=r"physics\.rating\.sigma_hlim_pa = -1: expected a finite number > 0 \(a stress in Pa\)"):
        GearMaterial(sigma_hlim_pa=-1)
