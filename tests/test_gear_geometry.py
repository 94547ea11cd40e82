"""Real gears in the contact model: manufacturing deviations per tooth and faults as geometry,
each against a hand-worked static case (the single pair that carries the load alone in the
middle of its single-contact zone: its static transmission error is ``F / k + gap``), and the
fast path against solve_ivp with them on."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gearnet.physics.contact.fast import simulate_contact_batch
from gearnet.physics.contact.model import (
    ContactModel,
    ContactSettings,
    contact_tables,
    simulate_contact_reference,
)
from gearnet.physics.dynamics.model import GearboxModel
from gearnet.physics.mesh.deviations import MemberDeviations, UnitDeviations, draw_unit_deviations
from gearnet.physics.mesh.faults import make_fault
from gearnet.physics.mesh.geometry import GearPair, contact_height
from gearnet.physics.mesh.stiffness import tooth_pair_stiffness

PAIR = GearPair()
SPAN = PAIR.engagement_span_rad
# pinion angles where tooth 0 carries the load alone (single zone 12.23-18.95 deg; the default
# 13 µm relief bands end at 12.16 deg and start at 19.02 deg)
THETA = np.radians(np.linspace(13.2, 18.2, 6))
TORQUE = 11.0


def _model(fault="healthy", deviations=None, **settings):
    f = make_fault(fault) if isinstance(fault, str) else fault
    return ContactModel(GearboxModel(), contact_tables(f, PAIR, ContactSettings(**settings), deviations))


def _te_um(cm, gear_offset=0):
    return np.array([cm.static_deflection(t, TORQUE, gear_offset) for t in THETA]) * 1e6


def _unit(pinion=None, gear=None):
    p = MemberDeviations.perfect("pinion", 19)
    g = MemberDeviations.perfect("gear", 48)
    return UnitDeviations(dataclasses.replace(p, **(pinion or {})), dataclasses.replace(g, **(gear or {})))


@pytest.fixture(scope="module")
def perfect_te():
    return _te_um(_model())


def test_single_pitch_error_shifts_the_static_te_by_its_size(perfect_te):
    """Pinion tooth 0 lies e = 2 µm back (single pitch deviation +e on it, -e on tooth 1): while
    it carries the load alone the static TE rises by e; the position is taken about the mean of
    the gear's 19 teeth, so by e (1 - 1/19) against the perfect gear, and the other teeth move by
    -e/19."""
    e = 2.0e-6
    pitch = np.zeros(19)
    pitch[0], pitch[1] = e, -e
    cm = _model(deviations=_unit(pinion={"pitch_m": pitch}))
    np.testing.assert_allclose(_te_um(cm) - perfect_te, e * 1e6 * 18 / 19, atol=1e-4)
    later = np.array([cm.static_deflection(t + 3 * 2 * math.pi / 19, TORQUE) for t in THETA]) * 1e6
    np.testing.assert_allclose(later - perfect_te, -e * 1e6 / 19, atol=1e-4)


def test_gear_tooth_error_reaches_the_pinion_tooth_it_meets(perfect_te):
    """Gear tooth 7 lies e = 3 µm back.  Pair 0 meets gear tooth (0 + gear_offset) mod 48: with
    gear_offset 7 the TE rises by e (47/48), with gear_offset 8 (tooth 8 meets) by -e/48; two
    meshes later (pinion tooth 2) gear tooth 7 + 2 meets."""
    e = 3.0e-6
    pitch = np.zeros(48)
    pitch[7], pitch[8] = e, -e
    cm = _model(deviations=_unit(gear={"pitch_m": pitch}))
    np.testing.assert_allclose(_te_um(cm, 7) - perfect_te, e * 1e6 * 47 / 48, atol=1e-4)
    np.testing.assert_allclose(_te_um(cm, 8) - perfect_te, -e * 1e6 / 48, atol=1e-4)
    two = np.array([cm.static_deflection(t + 2 * 2 * math.pi / 19, TORQUE, 5) for t in THETA]) * 1e6
    np.testing.assert_allclose(two - perfect_te, e * 1e6 * 47 / 48, atol=1e-4)


def test_profile_slope_and_form_add_their_value_at_the_contact_point(perfect_te):
    """Tooth 0's profile slope s (gap s (x - 1/2), x = psi / span) and form deviation (Legendre
    P2 shape of peak-to-valley f): the static TE follows them point by point."""
    s, f = 6.0e-6, 4.0e-6
    slope, form, coef = np.zeros(19), np.zeros(19), np.zeros((19, 3))
    slope[0], form[0] = s, f
    coef[0, 0] = 1.0 / 1.5  # P2(t) = (3t^2 - 1)/2 spans [-1/2, 1] on [-1, 1]: peak-to-valley 1.5
    cm = _model(deviations=_unit(pinion={"slope_m": slope, "form_m": form, "form_coef": coef}))
    x = THETA / SPAN  # tooth 0's pair angle is the pinion angle
    t = 2 * x - 1
    expected = s * (x - 0.5) + f * (1.5 * t * t - 0.5) / 1.5
    np.testing.assert_allclose(_te_um(cm) - perfect_te, expected * 1e6, atol=2e-3)


def _single_zone_heights():
    roll = PAIR.roll_start_rad + THETA
    a2 = PAIR.half_base_angle_rad("pinion")
    return roll, contact_height(roll - a2, a2, PAIR.base_radius_pinion_m)


def test_chipped_corner_carries_no_load(perfect_te):
    """A 4 mm x 8 mm chip (paper Eq. 16: L_c = L - z d_h / b + z d_h (d_h - b) / (b d_c) above
    d_h - b): the pair carries the load on L_c only, so in single contact its deflection is
    F / (k_healthy L_c / L): the static TE scales by L / L_c."""
    b, z, L = 4.0e-3, 8.0e-3, PAIR.face_width_m
    dh = PAIR.tooth_height_m("pinion")
    _, d = _single_zone_heights()
    assert np.all(d > dh - b)  # the single zone lies in the chipped band
    lc = L - z * dh / b + z * dh * (dh - b) / (b * d)
    cm = _model(make_fault("chipped", height_m=b, width_m=z))
    np.testing.assert_allclose(_te_um(cm) / perfect_te, L / lc, rtol=2e-4)


def test_pitted_band_loses_the_pits_share_of_contact_width(perfect_te):
    """Three 1 mm pits centred 2 mm up the flank: at contact height d they take w = 3 x 2
    sqrt(r^2 - (d - u)^2) of the face, which carries no load: the pair compliance is the
    Hertzian one of the remaining width plus every tooth-body compliance (the paper's pitted
    sections) over the loaded share (L - w) / L."""
    pit = make_fault("pitting", count=3, radius_m=1e-3, height_m=2.0e-3)
    roll, d = _single_zone_heights()
    L = PAIR.face_width_m
    w = 3 * 2 * np.sqrt(np.clip(1e-6 - (d - 2.0e-3) ** 2, 0.0, None))
    assert w.min() > 0.25 * L  # the single zone lies in the pitted band
    c = tooth_pair_stiffness(pit, PAIR, roll)  # the paper's reading: only Hertz sees w
    body = sum(1.0 / getattr(c, n) for n in ("k_b_pinion", "k_s_pinion", "k_a_pinion",
                                              "k_b_gear", "k_s_gear", "k_a_gear"))
    k_loaded = 1.0 / (1.0 / c.k_h + body * L / (L - w))
    k_h = tooth_pair_stiffness("healthy", PAIR, roll).k_pair
    cm = _model(pit)
    np.testing.assert_allclose(_te_um(cm) / perfect_te, k_h / k_loaded, rtol=2e-4)


@pytest.mark.parametrize("distribution", ["uniform", "archard"])
def test_wear_lies_back_by_its_depth_and_softens_the_tooth(distribution, perfect_te):
    """Wear of at most 0.2 mm: in single contact the static TE rises by the wear depth at the
    contact point plus F (1/k_worn - 1/k_healthy).  Archard (hand-worked): the depth is
    d_max |1 - (z1/z2) rho2/rho1| / (its value at the start of the active profile), rho1 =
    R_b1 phi, rho2 = a sin(alpha) - rho1."""
    wear = make_fault("wear", depth_m=0.2e-3, distribution=distribution)
    roll, _ = _single_zone_heights()

    def slip(phi):
        rho1 = PAIR.base_radius_pinion_m * phi
        return np.abs(1 - 19 / 48 * (PAIR.center_distance_m * math.sin(math.radians(20)) - rho1) / rho1)

    def depth_at(phi):
        if distribution == "uniform":
            return np.full(np.shape(phi), 0.2e-3)
        return 0.2e-3 * slip(phi) / slip(PAIR.roll_start_rad)

    depth = depth_at(roll)
    if distribution == "archard":
        assert slip(PAIR.roll_start_rad) > slip(PAIR.roll_end_rad)  # deepest at the pinion root
        assert depth.min() < 0.1 * depth.max()  # the pitch point is in the single zone
    # the pinion torque balance F (R_b1 - dg/dpsi) = M1: the worn flank's slope shortens the arm
    slope = (depth_at(roll + 1e-6) - depth_at(roll - 1e-6)) / 2e-6
    force = TORQUE / (PAIR.base_radius_pinion_m - slope)
    k_w = tooth_pair_stiffness(wear, PAIR, roll).k_pair
    k_h = tooth_pair_stiffness("healthy", PAIR, roll).k_pair
    cm = _model(wear)
    te = _te_um(cm)
    extra = (force / k_w - TORQUE / PAIR.base_radius_pinion_m / k_h) * 1e6
    assert np.all(k_w < k_h)
    np.testing.assert_allclose(te - perfect_te - extra, depth * 1e6, rtol=0.0,
                               atol=5e-3 * float(np.abs(extra).max()) + 2e-4 * depth.max() * 1e6)


def test_archard_wear_in_the_stiffness_model():
    """The worn sections: thinner than healthy where the flank wears (none below the first
    contact point), so the pair is softer than healthy (but at the first contact point, where
    the paper's worn force angle offsets the thinner tip: within 2e-6) and stiffer than
    uniform wear of the same depth."""
    roll = np.linspace(PAIR.roll_start_rad, PAIR.roll_end_rad, 41)
    k = {d: tooth_pair_stiffness(make_fault("wear", distribution=d), PAIR, roll).k_pair
         for d in ("uniform", "archard")}
    k_h = tooth_pair_stiffness("healthy", PAIR, roll).k_pair
    assert np.all(k["archard"][1:] < k_h[1:]) and k["archard"][0] < k_h[0] * (1 + 2e-6)
    assert np.all(k["archard"] > k["uniform"])
    w = make_fault("wear", distribution="archard")
    h0 = w.first_contact_height_m(PAIR)
    np.testing.assert_array_equal(w.wear_at_height(PAIR, np.array([0.0, 0.5 * h0])), 0.0)
    assert float(w.wear_at_height(PAIR, h0)) == pytest.approx(0.2e-3, rel=1e-9)


def test_fast_path_matches_solve_ivp_with_deviations_and_fault_geometry():
    """Grade-6 deviations on both gears, the run's gear tooth at mesh 0 and its runout, on the
    classes whose geometry changed: fast path within 1e-3 of solve_ivp (25.6 kHz read-out)."""
    dev = draw_unit_deviations(PAIR, 6, np.random.default_rng(5))
    fs, n, phase = 102400.0, int(0.008 * 102400), 0.7
    ecc = (dev.pinion.runout_m, dev.pinion.runout_phase_rad, dev.gear.runout_m, 1.3)
    for fault in (make_fault("healthy"), make_fault("wear", depth_m=0.05e-3, distribution="archard"),
                  make_fault("chipped")):
        cm = _model(fault, dev)
        x0 = cm.static_state(phase, TORQUE, 17, ecc)  # equilibrium with the runout too
        ref = simulate_contact_reference(cm, speed_rpm=1200.0, load_nm=TORQUE, phase_rad=phase,
                                         n_samples=n, fs_hz=fs, method="LSODA", rtol=1e-10, x0=x0,
                                         ecc=ecc, gear_offset=17)[:, 0]
        fast = simulate_contact_batch(cm, speed_rpm=1200.0, load_nm=TORQUE, phase_rad=[phase],
                                      fs_hz=fs, n_steps=n, x0=x0[None], ecc=[ecc],
                                      gear_offset=17).pinion_y[0]
        acc_f, acc_r = (np.diff(y, 2) * fs**2 for y in (fast, ref))
        err = float(np.sqrt(np.mean((acc_f - acc_r) ** 2) / np.mean(acc_r**2)))
        assert err < 1e-3, (fault.name, err)
        other = simulate_contact_batch(cm, speed_rpm=1200.0, load_nm=TORQUE, phase_rad=[phase],
                                       fs_hz=fs, n_steps=n, x0=x0[None], ecc=[ecc],
                                       gear_offset=18).pinion_y[0]
        assert np.abs(other - fast).max() > 1e-3 * np.abs(fast).max()  # another gear tooth meets


def test_static_state_of_a_tooth_standing_proud():
    """Tooth 0 stands 5 µm proud (material added): the static mesh deflection is negative
    (-5 µm + F/k), and the state built for it is an equilibrium (forces and torques balance to
    1e-4: the built state carries M1 / R_b1, the contact model's torque balance adds the
    1/2 k' d^2 term, 1.6e-5 here), where the former k_eff = F / delta construction failed."""
    pitch = np.zeros(19)
    pitch[0], pitch[1] = -5e-6, 5e-6
    cm = _model(deviations=_unit(pinion={"pitch_m": pitch}))
    theta = math.radians(15.0)
    x0 = cm.static_state(theta, TORQUE)
    delta = float(x0[:6] @ cm.model.w)
    assert delta == pytest.approx(cm.static_deflection(theta, TORQUE), rel=1e-12)
    assert delta < -4e-6
    gen, f, _ = cm.generalized_force(0.0, x0, 0.0, TORQUE, theta)
    load = TORQUE / PAIR.base_radius_pinion_m
    assert float(f.sum()) == pytest.approx(load, rel=1e-4)
    assert np.abs(gen[:2]).max() < 1e-4 * load and np.abs(gen[2:4]).max() < 1e-4 * TORQUE
