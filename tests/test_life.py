"""Damage laws and degradation histories (gearnet.physics.life) against closed forms, published
values and the properties a history must have."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gearnet.physics import GearPair
from gearnet.physics.life.growth import (
    ArchardWear,
    ParisLaw,
    archard_root_wear_m_per_cycle,
    critical_crack_depth_m,
    grow_crack,
    hertz_line_contact,
    nominal_root_stress_pa,
    root_chord_m,
    senb_geometry_factor,
    stress_intensity_mpa_sqrt_m,
)
from gearnet.physics.life.histories import HistorySettings, plan_histories


def test_paris_growth_equals_the_closed_form_for_a_constant_factor():
    # da/dN = C (Y s sqrt(pi a))^m integrates to N = (a1^(1-m/2) - a0^(1-m/2)) / (C (Y s sqrt(pi))^m (1 - m/2))
    law = ParisLaw(threshold_mpa_sqrt_m=0.0)
    c, m, y, s_mpa = law.c_m_per_cycle, law.exponent, 1.12, 120.0
    a0, a1 = 1.0e-3, 3.0e-3
    closed = (a1 ** (1 - m / 2) - a0 ** (1 - m / 2)) / (c * (y * s_mpa * math.sqrt(math.pi)) ** m * (1 - m / 2))
    depth, used = grow_crack(a0, 10 * closed, s_mpa * 1e6, 6e-3, law, stop_m=a1, factor=y)
    assert depth == pytest.approx(a1)
    assert used == pytest.approx(closed, rel=1e-6)
    # half the cycles: the closed form's depth after N cycles
    half = closed / 2
    expect = (a0 ** (1 - m / 2) + half * c * (y * s_mpa * math.sqrt(math.pi)) ** m * (1 - m / 2)) ** (1 / (1 - m / 2))
    assert grow_crack(a0, half, s_mpa * 1e6, 6e-3, law, factor=y)[0] == pytest.approx(expect, rel=1e-7)


def test_no_growth_below_the_threshold():
    law = ParisLaw()  # dK_th = 6 MPa sqrt(m)
    pair = GearPair()
    s = nominal_root_stress_pa(pair, 11.0)  # the rig's load: dK(1 mm) = 1.1 MPa sqrt(m)
    assert stress_intensity_mpa_sqrt_m(1e-3, s, root_chord_m(pair)) < law.threshold_mpa_sqrt_m
    assert grow_crack(1e-3, 1e9, s, root_chord_m(pair), law) == (1e-3, 1e9)


def test_senb_factor_against_the_tabulated_values():
    # Srawley 1976 / Tada: F(0) = 1.122 (the edge crack's 1.12), F(0.5) = 1.42, F(0.8) = 4.54
    assert senb_geometry_factor(0.0) == pytest.approx(1.122, abs=1e-3)
    assert senb_geometry_factor(0.5) == pytest.approx(1.42, abs=5e-3)
    assert senb_geometry_factor(0.8) == pytest.approx(4.54, abs=5e-3)
    with pytest.raises(ValueError, match="alpha"):
        senb_geometry_factor(1.0)


def test_pinion_root_and_paris_life_against_monitoring_facts():
    pair = GearPair()
    assert root_chord_m(pair) == pytest.approx(6.17e-3, abs=0.01e-3)  # s_Fn (MONITORING_FACTS)
    assert nominal_root_stress_pa(pair, 1.0) == pytest.approx(1.864e6, rel=1e-3)
    # 0.5 -> 0.8 W at 50 N m, martensitic constants, no threshold: 3.1e5 cycles (section 1.3)
    law = ParisLaw(threshold_mpa_sqrt_m=0.0)
    w = root_chord_m(pair)
    _, cycles = grow_crack(0.5e-3, 1e8, nominal_root_stress_pa(pair, 50.0), w, law, stop_m=0.8 * w)
    assert cycles == pytest.approx(3.1e5, rel=0.03)
    # the critical depth: half the chord unless K_IC comes first (it does with a brittle case)
    s = nominal_root_stress_pa(pair, 69.6)
    assert critical_crack_depth_m(s, w, ParisLaw()) == pytest.approx(0.5 * w)
    a_c = critical_crack_depth_m(s, w, ParisLaw(toughness_mpa_sqrt_m=10.0))
    assert a_c < 0.5 * w and stress_intensity_mpa_sqrt_m(a_c, s, w) == pytest.approx(10.0, rel=1e-8)


def test_hertz_and_archard_against_monitoring_facts():
    pair = GearPair()
    n1n2 = pair.center_distance_m * math.sin(pair.pressure_angle_rad)
    assert n1n2 == pytest.approx(36.67e-3, abs=0.01e-3)
    # start of contact (pinion root), two pairs, 11 N m: p0 464 MPa, a_H 16.5 um (section 2)
    sap = n1n2 - math.sqrt(pair.tip_radius_gear_m**2 - pair.base_radius_gear_m**2)
    p0, a_h = hertz_line_contact(pair, 11.0, sap, share=0.5)
    assert p0 == pytest.approx(464e6, rel=0.005) and a_h == pytest.approx(16.5e-6, rel=0.005)
    # wear at the pinion root, 11 N m, 1200 rpm, k = 1e-17: 0.047 um/h (section 3); linear in load
    per_h = archard_root_wear_m_per_cycle(pair, 11.0, 1200.0, ArchardWear(1e-17)) * 1200 * 60
    assert per_h == pytest.approx(0.047e-6, rel=0.02)
    assert archard_root_wear_m_per_cycle(pair, 22.0, 1200.0, ArchardWear(1e-17)) == pytest.approx(
        2 * archard_root_wear_m_per_cycle(pair, 11.0, 1200.0, ArchardWear(1e-17)), rel=1e-12)


@pytest.fixture(scope="module")
def histories():
    st = HistorySettings(units=12, seed=7)
    return st, plan_histories(st)


def test_history_severity_monotone_rul_steps_and_failure_at_the_critical_size(histories):
    st, hs = histories
    pair = GearPair()
    failed = 0
    for h in hs:
        sev = np.array([i.true_severity for i in h.inspections])
        t = np.array([i.time_h for i in h.inspections])
        assert np.all(np.diff(sev) >= 0), f"unit {h.unit}: severity not monotone"
        assert np.allclose(np.diff(t[: len(t) - (0 if h.censored else 1)]), st.inspection_h)
        if h.mode is None:
            assert np.all(sev == 0) and all(math.isnan(i.rul_h) for i in h.inspections)
            continue
        rul = np.array([i.rul_h for i in h.inspections])
        assert np.allclose(rul, h.failure_h - t)  # the true remaining life
        if h.censored:
            continue
        failed += 1
        # rul falls by inspection_h per inspection, and the last record is the failure itself
        assert np.allclose(-np.diff(rul[:-1]), st.inspection_h)
        last = h.inspections[-1]
        assert last.rul_h == 0.0 and last.true_severity == 1.0 and last.time_h == h.failure_h
        assert 0 < h.failure_h - h.inspections[-2].time_h <= st.inspection_h + 1e-12
        if h.mode == "crack":
            w = root_chord_m(pair)
            assert h.failure_size == pytest.approx(critical_crack_depth_m(nominal_root_stress_pa(pair, last.load_nm),
                                                                          w, st.crack))
            assert last.class_name == "broken"
        healthy = [i for i in h.inspections if i.class_name == "healthy"]
        assert all(i.time_h < h.initiation_h for i in healthy)
        assert all(i.time_h >= h.initiation_h for i in h.inspections if i.class_name != "healthy")
    assert failed >= 4
    assert sum(h.mode is None for h in hs) == st.n_censored == 3


def test_history_settings_errors_name_the_key():
    from gearnet.physics.life.histories import HistorySettings as HS

    base = {"units": 4, "modes": ["crack"], "inspection_h": 0.1, "horizon_h": 1.0, "load_nm": 69.6,
            "speed_rpm": 1200.0}
    with pytest.raises(ValueError, match="data.modes"):
        HS.from_mapping({**base, "modes": ["chipped"]}, case_depth_m=4.8e-4, seed=0)
    with pytest.raises(ValueError, match="data.life.crack"):
        HS.from_mapping({**base, "life": {"crack": {"c": 1}}}, case_depth_m=4.8e-4, seed=0)
    with pytest.raises(ValueError, match="data.horizon_h"):
        HS.from_mapping({**base, "horizon_h": 0.01}, case_depth_m=4.8e-4, seed=0)


def test_histories_need_the_contact_mesh():
    # the units' ISO 1328 deviations live on tooth pairs, which only the contact mesh has: the
    # linear mesh (physics=paper) is refused, naming the key
    from gearnet.config import compose, simulation_settings
    from gearnet.physics.life.generator import history_settings

    with pytest.raises(ValueError, match="physics.mesh=contact"):
        history_settings(*simulation_settings(compose(["data=histories", "physics=paper"])))
    st = history_settings(*simulation_settings(compose(["data=histories"])))
    assert st.units == 24 and st.n_censored == 6
