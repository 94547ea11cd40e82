"""ISO 1328 manufacturing deviations per physical gear (gearnet.physics.mesh.deviations): the
tolerances against CONTACT_FACTS section 5 and the standard's formulas, every draw within its
grade, the documented distributions, closure of the pitches, reproducibility, bad grades."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats

from gearnet.physics.contact.model import iso1328_runout_um
from gearnet.physics.mesh.deviations import (
    SYSTEMATIC_SHARE,
    MemberDeviations,
    draw_member_deviations,
    draw_unit_deviations,
    iso1328_tolerances,
)
from gearnet.physics.mesh.geometry import GearPair

PAIR = GearPair()
COS_A = math.cos(PAIR.pressure_angle_rad)


def _basis(x):
    """Legendre polynomials of degree 2, 3, 4 at 2x - 1 (the form shapes' basis), by numpy."""
    return np.stack([np.polynomial.legendre.Legendre.basis(n)(2 * np.asarray(x) - 1) for n in (2, 3, 4)])


def test_tolerances_match_contact_facts_table():
    # CONTACT_FACTS section 5 (ISO 1328 tables, rounded to 0.5 µm below 10, 1 µm above):
    # f_pt / F_r / f_fa of the pinion (d 60.8 mm) and the gear (d 153.6 mm), grades 5-8
    table = {5: ((6, 15, 6), (6.5, 20, 7)), 6: ((8.5, 21, 8.5), (9, 28, 9.5)),
             7: ((12, 30, 12), (13, 40, 14)), 8: ((17, 43, 17), (18, 56, 19))}
    for grade, rows in table.items():
        for d, (f_pt, f_r, f_fa) in zip((0.0608, 0.1536), rows, strict=True):
            tol = iso1328_tolerances(3.2e-3, d, grade)
            assert tol.single_pitch_um == pytest.approx(f_pt, abs=0.5)
            assert tol.runout_um == pytest.approx(f_r, abs=0.6)
            assert tol.profile_form_um == pytest.approx(f_fa, abs=0.5)
            assert tol.runout_um == pytest.approx(iso1328_runout_um(3.2e-3, d, grade), rel=1e-12)


def test_profile_slope_tolerance_by_hand():
    # f_Ha = 2 sqrt(m) + 0.14 sqrt(d) + 0.5 at grade 5, m = sqrt(2 x 3.5) (interval 2-3.5 mm),
    # d = sqrt(50 x 125) (interval 50-125 mm): 4.998 µm; grade 6 x sqrt(2) = 7.07 µm
    m, d = math.sqrt(7.0), math.sqrt(50.0 * 125.0)
    q5 = 2 * math.sqrt(m) + 0.14 * math.sqrt(d) + 0.5
    assert q5 == pytest.approx(4.998, abs=1e-3)
    assert iso1328_tolerances(3.2e-3, 0.0608, 6).profile_slope_um == pytest.approx(q5 * math.sqrt(2), rel=1e-12)
    assert iso1328_tolerances(3.2e-3, 0.0608, 6).total_pitch_um == pytest.approx(21.4 / 0.8, abs=0.1)


@pytest.mark.parametrize("member", ["pinion", "gear"])
@pytest.mark.parametrize("grade", [3, 6, 9])
def test_every_draw_is_within_its_grade(member, grade):
    d = 2 * (PAIR.pitch_radius_pinion_m if member == "pinion" else PAIR.pitch_radius_gear_m)
    tol = iso1328_tolerances(PAIR.module_m, d, grade)
    rng = np.random.default_rng(7)
    x = np.linspace(0.0, 1.0, 501)
    for _ in range(300):
        dev = draw_member_deviations(PAIR, member, grade, rng)
        assert dev.teeth == PAIR.teeth(member)
        assert abs(dev.pitch_m.sum()) < 1e-18  # the pitches of a gear close the revolution
        assert np.abs(dev.pitch_m).max() <= tol.single_pitch_um * 1e-6 * COS_A * (1 + 1e-12)
        cum = np.cumsum(dev.pitch_m)
        assert cum.max() - cum.min() <= tol.total_pitch_um * 1e-6 * COS_A * (1 + 1e-12)
        # the position is the running sum: f_pt,i = P_i - P_(i-1), around the gear
        np.testing.assert_allclose(np.diff(dev.position_m, prepend=dev.position_m[-1]), dev.pitch_m,
                                   atol=1e-18)
        assert np.abs(dev.slope_m).max() <= tol.profile_slope_um * 1e-6
        prof = dev.profile_m(x)
        form = prof - dev.slope_m[:, None] * (x - 0.5)
        assert np.all(np.ptp(form, axis=1) <= tol.profile_form_um * 1e-6 * (1 + 1e-3))
        # the tooth's own shape and the gear's shape, each of its drawn peak-to-valley
        own = dev.form_m[:, None] * (dev.form_coef @ _basis(x))
        np.testing.assert_allclose(np.ptp(own, axis=1), dev.form_m, rtol=2e-3, atol=1e-15)
        common = dev.systematic_form_m * (dev.systematic_form_coef @ _basis(x))
        assert np.ptp(common) == pytest.approx(dev.systematic_form_m, rel=2e-3, abs=1e-15)
        np.testing.assert_allclose(form, own + common[None, :], atol=1e-18)
        assert 0.0 <= dev.runout_m <= 0.5 * tol.runout_um * 1e-6
        assert 0.0 <= dev.runout_phase_rad < 2 * math.pi


def test_distributions_are_the_documented_ones():
    """sd tol/4 (Cp 4/3), truncated at 4 sd, of the share drawn: the gears' systematic slopes
    have the sample sd of ``s tol / 4`` and the teeth's scatter about them that of
    ``(1 - s) tol / 4`` (s = 0.75), each times the truncated normal's sd 0.99946
    (scipy.stats.truncnorm); the single pitches, whose closure shrinks them by sqrt((z - 1) / z),
    ``tol / 4``."""
    tol = iso1328_tolerances(PAIR.module_m, 2 * PAIR.pitch_radius_pinion_m, 6)
    rng = np.random.default_rng(11)
    devs = [draw_member_deviations(PAIR, "pinion", 6, rng) for _ in range(1500)]
    trunc = scipy.stats.truncnorm(-4, 4).std()
    s = SYSTEMATIC_SHARE
    t_ha = tol.profile_slope_um * 1e-6
    systematic = np.array([d.systematic_slope_m for d in devs])
    assert systematic.std() == pytest.approx(trunc * s * t_ha / 4, rel=0.04)
    scatter = np.concatenate([d.slope_m - d.systematic_slope_m for d in devs])
    assert scatter.std() == pytest.approx(trunc * (1 - s) * t_ha / 4, rel=0.03)
    assert abs(scatter.mean()) < 0.05 * scatter.std() and abs(systematic.mean()) < 0.08 * systematic.std()
    pitch = np.concatenate([d.pitch_m for d in devs])
    z = PAIR.teeth_pinion
    assert pitch.std() == pytest.approx(trunc * tol.single_pitch_um * 1e-6 * COS_A / 4 * math.sqrt((z - 1) / z),
                                        rel=0.03)
    # form amplitudes: half-normal of the share's tol / 4 (mean sd sqrt(2/pi)); runout: of F_r / 8
    half = scipy.stats.truncnorm(0, 4).mean()
    t_fa = tol.profile_form_um * 1e-6
    form = np.concatenate([d.form_m for d in devs])
    assert form.mean() == pytest.approx(half * (1 - s) * t_fa / 4, rel=0.04)
    common = np.array([d.systematic_form_m for d in devs])
    assert common.mean() == pytest.approx(half * s * t_fa / 4, rel=0.06)
    runout = np.array([d.runout_m for d in devs])
    assert runout.mean() == pytest.approx(math.sqrt(2 / math.pi) * tol.runout_um * 1e-6 / 8, rel=0.08)


def test_two_gear_sets_differ_by_their_systematic_slopes():
    """The mean slope of a gear is its systematic slope plus the mean of its teeth's scatter,
    whose sd is (1 - s) f_Ha / 4 / sqrt(z): two gear sets' mean slopes differ by their drawn
    systematic values, to within 4 such standard errors (and by far more than that when the
    whole tolerance is drawn per tooth, as before issue 29, the gears' means differ only by the
    teeth's scatter)."""
    tol = iso1328_tolerances(PAIR.module_m, 2 * PAIR.pitch_radius_pinion_m, 6)
    z = PAIR.teeth_pinion
    se = (1 - SYSTEMATIC_SHARE) * tol.profile_slope_um * 1e-6 / 4 / math.sqrt(z)
    a, b = (draw_unit_deviations(PAIR, 6, np.random.default_rng(seed)).pinion for seed in (21, 22))
    assert a.systematic_slope_m != b.systematic_slope_m
    difference = a.slope_m.mean() - b.slope_m.mean()
    assert difference == pytest.approx(a.systematic_slope_m - b.systematic_slope_m, abs=4 * math.sqrt(2) * se)
    assert abs(a.systematic_slope_m - b.systematic_slope_m) > 8 * math.sqrt(2) * se  # these two seeds
    per_tooth = draw_member_deviations(PAIR, "pinion", 6, np.random.default_rng(21), systematic_share=0.0)
    assert per_tooth.systematic_slope_m == 0.0 and per_tooth.systematic_form_m == 0.0
    with pytest.raises(ValueError, match="data.profile_systematic_share"):
        draw_member_deviations(PAIR, "pinion", 6, np.random.default_rng(1), systematic_share=1.5)


def test_a_gear_is_its_generator_state_and_perfect_is_zero():
    a = draw_unit_deviations(PAIR, 6, np.random.default_rng(3))
    b = draw_unit_deviations(PAIR, 6, np.random.default_rng(3))
    c = draw_unit_deviations(PAIR, 6, np.random.default_rng(4))
    for m in ("pinion", "gear"):
        np.testing.assert_array_equal(getattr(a, m).pitch_m, getattr(b, m).pitch_m)
        assert not np.array_equal(getattr(a, m).pitch_m, getattr(c, m).pitch_m)
    assert a.gear.teeth == 48 and not a.is_perfect
    p = draw_unit_deviations(PAIR, None, np.random.default_rng(3))
    assert p.is_perfect and not p.pinion.gap_m(np.linspace(0, 1, 5)).any()
    assert MemberDeviations.perfect("gear", 48).is_perfect


@pytest.mark.parametrize("grade", [-1, 13, 6.5, "6", True])
def test_bad_grade_names_the_key_and_the_range(grade):
    with pytest.raises(ValueError, match=r"data.iso_grade = .*integer 0..12.*or null"):
        draw_member_deviations(PAIR, "pinion", grade, np.random.default_rng(0))
