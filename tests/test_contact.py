"""One-way pair contact (gearnet.physics.contact.model, contact_fast): geometry against CONTACT_FACTS,
no tensile force, statics, energy balance, extended contact of a missing tooth's neighbours,
fast path against solve_ivp, determinism, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gearnet.physics.contact.fast import piece_minima, simulate_contact_batch
from gearnet.physics.contact.model import (
    ContactModel,
    ContactSettings,
    contact_tables,
    corner_gaps_m,
    iso1328_runout_um,
    simulate_contact_reference,
)
from gearnet.physics.dynamics.model import GearboxModel
from gearnet.physics.mesh.faults import make_fault
from gearnet.physics.mesh.geometry import GearPair
from gearnet.physics.mesh.stiffness import tooth_pair_stiffness

PAIR = GearPair()
FS = 102400.0


def _model(fault="healthy", **settings) -> ContactModel:
    f = make_fault(fault) if isinstance(fault, str) else fault
    return ContactModel(GearboxModel(), contact_tables(f, PAIR, ContactSettings(**settings)))


@pytest.fixture(scope="module")
def missing():
    return _model("broken")


def test_corner_gaps_match_contact_facts_table():
    # CONTACT_FACTS section 1 (independent implementation, brute-force distance to 1 nm)
    dpsi = np.radians([0.25, 0.5, 1, 2, 3, 3.36])
    before, after = corner_gaps_m(PAIR, dpsi, dpsi)
    np.testing.assert_allclose(before * 1e6, [0.84, 3.24, 12.36, 46.7, 101.7, 126.5], rtol=6e-3)
    np.testing.assert_allclose(after * 1e6, [0.33, 1.32, 5.32, 21.7, 49.8, 62.9], rtol=1.5e-2)


def test_corner_gap_of_a_low_break_is_continuous_and_never_negative():
    """A tooth broken at half height: its corner crosses the line of centres, where the gear's
    involute parameter wraps by 2 pi.  The gap must grow continuously (no 2 pi R_b2 jump, whose
    C2 spline would ring ~100 µm below zero: a spurious deep penetration) and its spline must
    stay >= 0 everywhere."""
    from gearnet.physics.contact.model import GAP_CAP_M
    from gearnet.physics.contact.splines import spline_value

    for loss in (0.5, 0.6):
        tb = contact_tables(make_fault("broken", loss_fraction=loss), PAIR, ContactSettings())
        gp = tb.gp[1]
        below = gp < GAP_CAP_M
        assert np.all(np.diff(gp) >= 0.0)
        assert np.diff(gp)[below[1:]].max() < 2e-5  # < 20 µm per 0.04 deg step below the cap
        psi = np.linspace(tb.psi0, tb.psi_end, 100001)
        val, _ = spline_value(tb.gpc, np.ones(psi.size, dtype=np.int64), tb.psi0, tb.dpsi, psi)
        assert val.min() > -1e-9
    # the wrap leaves the small-angle gaps alone: the 2 deg gap after the end is the
    # closed-form-matched CONTACT_FACTS value for the full tooth (21.7 µm)
    _, after = corner_gaps_m(PAIR, 0.0, math.radians(2.0))
    assert float(after) * 1e6 == pytest.approx(21.7, rel=1.5e-2)


def test_iso1328_runout_matches_table():
    # CONTACT_FACTS section 5: F_r of the pinion (d 60.8 mm) and gear (d 153.6 mm), grades 5-8
    for grade, fr_p, fr_g in ((5, 15, 20), (6, 21, 28), (7, 30, 40), (8, 43, 56)):
        assert iso1328_runout_um(3.2e-3, 0.0608, grade) == pytest.approx(fr_p, abs=0.6)
        assert iso1328_runout_um(3.2e-3, 0.1536, grade) == pytest.approx(fr_g, abs=0.6)


def test_static_transmission_error_matches_contact_facts():
    # CONTACT_FACTS section 2 (ideal involute, 11 N m, extended contact): single contact
    # 0.587-0.658 µm, double contact 0.365-0.405 µm
    cm = _model(tip_relief_kind="none")
    theta = np.radians(np.linspace(0.0, 18.947, 80, endpoint=False))
    ste = np.array([cm.static_deflection(t, 11.0) for t in theta]) * 1e6
    single = (theta > np.radians(12.9)) & (theta < np.radians(18.3))
    double = (theta < np.radians(11.5))
    assert 0.58 < ste[single].min() and ste[single].max() < 0.67
    assert 0.36 < ste[double].min() and ste[double].max() < 0.41


def test_partial_breakage_stiffness():
    roll = np.linspace(PAIR.roll_start_rad, PAIR.roll_end_rad, 50)
    k_h = tooth_pair_stiffness("healthy", PAIR, roll).k_pair
    width = tooth_pair_stiffness(make_fault("broken", loss_fraction=0.25, loss_mode="width"), PAIR, roll)
    np.testing.assert_allclose(width.k_pair, 0.75 * k_h, rtol=1e-12)  # every term is ∝ width
    tip = make_fault("broken", loss_fraction=0.1, loss_mode="height")  # 0.72 mm off the tip
    lost = math.degrees(PAIR.roll_end_rad - tip.contact_end_roll_rad(PAIR))
    assert lost == pytest.approx(2.8, abs=0.1)  # CONTACT_FACTS section 4 table
    k_tip = tooth_pair_stiffness(tip, PAIR, roll).k_pair
    alive = roll <= tip.contact_end_roll_rad(PAIR)
    np.testing.assert_array_equal(k_tip[alive], k_h[alive])
    assert np.all(k_tip[~alive] == 0)
    assert make_fault("broken", loss_fraction=0.7).contact_end_roll_rad(PAIR) == -math.inf
    assert make_fault("broken").missing and not tip.missing


def test_tip_relief_is_kept_below_a_break():
    """A tooth broken from the tip keeps the relief of the flank that is left: its gap equals the
    healthy tooth's at every roll angle below the break line.  Hand-worked at the break line of a
    10 % height loss (5 µm linear relief over 0.39 of the 31.18 deg path, 12.16 deg; the break
    takes the last 2.83 deg, CONTACT_FACTS section 4): 5 * (12.16 - 2.83) / 12.16 = 3.84 µm, and
    past it the sharp break corner's gap rises from that value."""
    settings = ContactSettings(tip_relief_um=5.0, tip_relief_length=0.39)
    tip = make_fault("broken", loss_fraction=0.1, loss_mode="height")
    tb = contact_tables(tip, PAIR, settings)
    healthy, broken = tb.gp[0], tb.gp[1]
    span = PAIR.engagement_span_rad
    psi_break = tip.contact_end_roll_rad(PAIR) - PAIR.roll_start_rad
    below = tb.psi <= psi_break
    np.testing.assert_array_equal(broken[below], healthy[below])
    band = 0.39 * span
    lost = span - psi_break
    assert math.degrees(band) == pytest.approx(12.16, abs=0.01)
    assert math.degrees(lost) == pytest.approx(2.83, abs=0.02)
    at_break = 5e-6 * (band - lost) / band
    assert at_break * 1e6 == pytest.approx(3.84, abs=0.01)
    i = int(np.flatnonzero(below)[-1])
    assert healthy[i] == pytest.approx(5e-6 * (band - (span - tb.psi[i])) / band, rel=1e-12)
    after = tb.psi > psi_break
    _, g_corner = corner_gaps_m(PAIR, 0.0, tb.psi[after] - psi_break,
                                tip_radius_pinion_m=PAIR.tip_radius_pinion_m - tip.height_loss_m(PAIR))
    np.testing.assert_allclose(broken[after][:40], at_break + g_corner[:40], rtol=1e-9, atol=1e-15)
    # below the break the relief is what carries the load at 11 N m (static deflection ~0.6 µm
    # against 3.84 µm of relief at the break line): the broken tooth's static TE is the healthy one's
    cm_h, cm_b = _model("healthy", tip_relief_um=5.0, tip_relief_length=0.39), ContactModel(GearboxModel(), tb)
    for theta in np.radians([2.0, 8.0, 15.0, 29.5]):
        assert cm_b.static_deflection(theta, 11.0) == pytest.approx(cm_h.static_deflection(theta, 11.0), rel=1e-6)


def test_no_tensile_force_and_neighbour_touches_early(missing):
    """Instrumented run with a missing tooth: no pair force is ever negative, the mesh loses
    contact, and tooth 1 carries load before its nominal start (extended contact)."""
    n = int(0.12 * FS)
    out = simulate_contact_batch(missing, speed_rpm=1200.0, load_nm=11.0, phase_rad=[0.05],
                                 fs_hz=FS, n_steps=n, states=True, forces=True)
    f = out.pair_forces[0]
    assert f.min() >= 0.0
    assert f.sum(axis=1).max() > 385.0  # the impact exceeds the tooth load
    assert f[:, 0].max() == 0.0  # the missing tooth never touches
    t = np.arange(n) / FS
    theta1 = 0.05 + 2 * np.pi * 20.0 * t + out.states[0][:, 2]
    psi_1 = np.mod(theta1 - 2 * np.pi / 19, 2 * np.pi)  # tooth 1 since its nominal start
    early = (psi_1 > 2 * np.pi - np.radians(6.0))
    assert f[early, 1].max() > 0.05 * 385.0  # loaded before its nominal start
    # a pair that touches early never touches more than ~3.4 deg early (mid single zone)
    touching = early & (f[:, 1] > 0)
    assert np.degrees(2 * np.pi - psi_1[touching]).max() < 3.5


def test_low_speed_te_equals_static_solution():
    """At 10 rpm the dynamic mesh deflection follows the independent static solution."""
    cm = _model()
    fs, speed, phase = 20000.0, 10.0, 0.3
    n = int(0.9 * fs)
    out = simulate_contact_batch(cm, speed_rpm=speed, load_nm=11.0, phase_rad=[phase], fs_hz=fs,
                                 n_steps=n, states=True, substeps=2)
    x = out.states[0]
    w = cm.model.w
    t = np.arange(n) / fs
    idx = np.linspace(int(0.5 * fs), n - 1, 25).astype(int)
    dyn = x[idx, :6] @ w
    theta1 = phase + 2 * np.pi * speed / 60 * t[idx] + x[idx, 2]
    stat = np.array([cm.static_deflection(th, 11.0) for th in theta1])
    np.testing.assert_allclose(dyn, stat, rtol=5e-3, atol=2e-3 * stat.mean())


def test_energy_balance(missing):
    """E(t) - E(0) = work of the motor and load torques - dissipation, over an impact."""
    fs, n = 4 * FS, int(0.03 * 4 * FS)
    out = simulate_contact_batch(missing, speed_rpm=1200.0, load_nm=11.0, phase_rad=[0.05],
                                 fs_hz=fs, n_steps=n, states=True, substeps=1)
    x = out.states[0]
    t = np.arange(n) / fs
    terms = [missing.energy_terms(ti, xi, 2 * np.pi * 20.0, 11.0, 0.05) for ti, xi in zip(t, x, strict=True)]
    e = np.array([d.energy for d in terms])
    p_net = np.array([d.p_in - d.p_diss for d in terms])
    work = np.concatenate([[0.0], np.cumsum(0.5 * (p_net[1:] + p_net[:-1]) / fs)])
    diss = np.sum(0.5 * (np.array([d.p_diss for d in terms])[1:] +
                         np.array([d.p_diss for d in terms])[:-1]) / fs)
    resid = (e - e[0]) - work
    assert diss > 0
    assert np.abs(resid).max() < 1e-2 * diss


@pytest.mark.parametrize("fault", ["healthy", "broken"])
def test_fast_path_matches_solve_ivp(fault):
    cm = _model(fault if fault == "healthy" else make_fault("broken", loss_fraction=0.25))
    n = int(0.008 * FS)
    ref = simulate_contact_reference(cm, speed_rpm=1200.0, load_nm=11.0, phase_rad=0.2,
                                     n_samples=n, fs_hz=FS, method="LSODA", rtol=1e-10)
    fast = simulate_contact_batch(cm, speed_rpm=1200.0, load_nm=11.0, phase_rad=[0.2], fs_hz=FS,
                                  n_steps=n, substeps=2, states=True).states[0]
    scale = np.abs(ref[:, :6]).max(axis=0)
    assert np.all(np.abs(fast[:, :6] - ref[:, :6]).max(axis=0) <= 2e-3 * scale)
    acc_f, acc_r = (np.diff(s[:, 0], 2) * FS**2 for s in (fast, ref))
    assert np.sqrt(np.mean((acc_f - acc_r) ** 2) / np.mean(acc_r**2)) < 5e-3


def _accel_error(fast_y, ref_y):
    acc_f, acc_r = (np.diff(y, 2) * FS**2 for y in (fast_y, ref_y))
    return float(np.sqrt(np.mean((acc_f - acc_r) ** 2) / np.mean(acc_r**2)))


def test_fast_path_with_runout_and_halving_at_contact_changes():
    """With grade-6 runout the fast path follows solve_ivp within 1e-3 (25.6 kHz read-out needs
    less), and redoing a step by halving where the contact status changes is what gets it there
    (no halving: tens of times the error)."""
    cm = _model(make_fault("broken", loss_fraction=0.25))
    ecc = (7.5e-6, 0.4, 1.0e-5, 2.1)
    n, phase = int(0.01 * FS), 6.0
    x0 = cm.static_state(phase, 11.0)
    ref = simulate_contact_reference(cm, speed_rpm=1200.0, load_nm=11.0, phase_rad=phase,
                                     n_samples=n, fs_hz=FS, method="LSODA", rtol=1e-10, x0=x0,
                                     ecc=ecc)[:, 0]
    err = {}
    for depth in (0, 8):
        y = simulate_contact_batch(cm, speed_rpm=1200.0, load_nm=11.0, phase_rad=[phase],
                                   fs_hz=FS, n_steps=n, x0=x0[None], ecc=[ecc],
                                   event_depth=depth).pinion_y[0]
        err[depth] = _accel_error(y, ref)
    assert err[8] < 1e-3
    assert err[0] > 10.0 * err[8]


def test_piece_minima_bound_every_cubic_piece():
    """The kernel's skip test uses a lower bound of each spline piece: the hand-worked minimum of
    x^3 - x on [0, 1] (at 1/sqrt(3)), and no piece of a real table dips below its bound."""
    c = np.array([[1.0, 0.0, -1.0, 0.0], [0.0, 0.0, 2.0, 1.0], [0.0, -1.0, 0.0, 0.0]])
    np.testing.assert_allclose(piece_minima(c, 1.0), [-2.0 / (3.0 * math.sqrt(3.0)), 1.0, -1.0],
                               atol=2e-15)
    tb = _model("chipped").tables
    x = np.linspace(0.0, tb.dpsi, 65)
    for coef in (tb.gpc, tb.ggc):
        v = ((coef[..., 0, None] * x + coef[..., 1, None]) * x + coef[..., 2, None]) * x + coef[..., 3, None]
        bound = piece_minima(coef, tb.dpsi)
        assert np.all(v.min(axis=-1) >= bound)
        assert np.all(v.min(axis=-1) - bound < 1e-12 + 1e-9 * np.abs(v).max(axis=-1))


def test_batch_is_bit_identical_to_single_runs():
    cm = _model()
    args = dict(fs_hz=FS, n_steps=2000, substeps=2)
    both = simulate_contact_batch(cm, speed_rpm=[1200.0, 1180.0], load_nm=[11.0, 10.0],
                                  phase_rad=[0.1, 2.0], ecc=[(1e-5, 0.3, 0, 0), (0, 0, 1e-5, 1.0)],
                                  **args).pinion_y
    one = simulate_contact_batch(cm, speed_rpm=1180.0, load_nm=10.0, phase_rad=[2.0],
                                 ecc=[(0, 0, 1e-5, 1.0)], **args).pinion_y
    np.testing.assert_array_equal(both[1], one[0])
    assert not np.array_equal(both[0], both[1])


@pytest.mark.parametrize(("call", "match"), [
    (lambda: make_fault("broken", loss_fraction=0.0), "loss_fraction"),
    (lambda: make_fault("broken", loss_fraction=1.5), "loss_fraction"),
    (lambda: make_fault("broken", loss_mode="depth"), "loss_mode"),
    (lambda: ContactSettings(tip_relief_um=-1.0), "tip_relief_um"),
    (lambda: ContactSettings(tip_relief_length=1.2), "tip_relief_length.*longer than the profile"),
    (lambda: ContactSettings(backlash_um=-5.0), "backlash_um"),
    (lambda: ContactSettings(mesh="spring"), "physics.mesh"),
    (lambda: ContactSettings(tip_relief_kind="cubic"), "tip_relief_kind"),
])
def test_bad_contact_parameters(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_fast_path_lanes_do_not_change_the_result():
    cm = _model()
    args = dict(speed_rpm=[1200.0, 1190.0, 1180.0], load_nm=11.0, phase_rad=[0.1, 1.0, 2.0],
                fs_hz=FS, n_steps=1500, ecc=[(1e-5, 0.3, 0, 0), (0, 0, 0, 0), (0, 0, 1e-5, 1.0)])
    ref = simulate_contact_batch(cm, lanes=1, **args).pinion_y
    for lanes in (2, 3, 8):
        np.testing.assert_array_equal(simulate_contact_batch(cm, lanes=lanes, **args).pinion_y, ref)
    with pytest.raises(ValueError, match="lanes"):
        simulate_contact_batch(cm, lanes=0, **args)
    with pytest.raises(ValueError, match="lanes = 9: expected at most 8"):
        simulate_contact_batch(cm, lanes=9, **args)
    with pytest.raises(ValueError, match="event_depth"):
        simulate_contact_batch(cm, event_depth=-1, **args)
