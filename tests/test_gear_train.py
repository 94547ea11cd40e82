"""Gear trains (gearnet.physics.train): the one-stage train against the single pair's contact
model, the two-stage train's static TE per mesh against each mesh alone (the other rigid), the
fast path against solve_ivp, the healthy spectrum's shaft and mesh orders, bad settings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gearnet.physics.contact.model import ContactModel, ContactSettings, contact_tables
from gearnet.physics.dynamics.model import GearboxModel
from gearnet.physics.mesh.faults import make_fault
from gearnet.physics.mesh.geometry import GearPair
from gearnet.physics.train.model import TrainModel
from gearnet.physics.train.settings import StageSpec, TrainSettings

LOAD_NM = 20.0
TWO = TrainSettings(stages=(StageSpec(19, 48), StageSpec(23, 41)))


def _pair_model(fault="healthy") -> ContactModel:
    return ContactModel(GearboxModel(), contact_tables(make_fault(fault), GearPair(), ContactSettings()))


@pytest.mark.parametrize("fault", ["healthy", "broken"])
def test_one_stage_train_has_the_pair_equations_to_the_bit(fault):
    """The train built from a single pair's contact model evaluates the same right-hand side
    (every state, runout and gear-tooth alignment): the one-stage train is the 6-DOF model."""
    cm = _pair_model(fault)
    tm = TrainModel.from_contact(cm)
    assert tm.n_state == 14
    rng = np.random.default_rng(3)
    x0 = cm.static_state(0.3, 69.6)
    scale = np.abs(x0).max() * 1e-3 * np.r_[np.full(6, 1e-3), np.ones(8)]
    for _ in range(30):
        x = x0 + rng.normal(size=14) * scale
        t = rng.uniform(0.0, 0.01)
        ecc = (rng.uniform(0, 2e-5), rng.uniform(0, 6), rng.uniform(0, 2e-5), rng.uniform(0, 6))
        g = int(rng.integers(0, 48))
        np.testing.assert_array_equal(tm.rhs(t, x, 125.6, 69.6, 0.3, [ecc], [g]),
                                      cm.rhs(t, x, 125.6, 69.6, 0.3, ecc, g))


def test_one_stage_train_has_the_pair_modes_and_the_two_stage_train_its_steps():
    cm = _pair_model()
    tm = TrainModel.from_contact(cm)
    np.testing.assert_allclose(tm.natural_frequencies_hz()[1:], cm.model.natural_frequencies_hz(cm.tables.k_back)[1:],
                               rtol=1e-10)
    assert tm.substeps_for(102400.0) == 1  # the pair's 9.7 kHz mode: 10.6 steps per period
    assert tm.internal_factor_for(25600.0) == 4  # the default dataset's 25.6 kHz x 4
    two = TrainModel.from_settings(TWO)  # solid-disc gears: a lighter input pinion, a higher mode
    f_max = two.natural_frequencies_hz()[-1]
    assert two.substeps_for(102400.0) == math.ceil(10 * f_max / 102400.0) >= 2
    assert two.internal_factor_for(25600.0) == math.ceil(10 * f_max / 25600.0) > 4


def test_one_stage_static_state_has_the_pair_static_deflection():
    cm = _pair_model("broken")
    tm = TrainModel.from_contact(cm)
    for theta in (0.3, 1.7, 4.0):
        x = tm.static_state(theta, 69.6)
        assert tm.mesh_deflections(x)[0] == pytest.approx(cm.static_deflection(theta, 69.6), rel=1e-9)
        assert np.all(x[6:12] == 0.0) and x[13] == 69.6


def _linear_start(tm: TrainModel, load_nm: float) -> np.ndarray:
    """A first Newton iterate that knows nothing of the contact solution: each mesh's nominal
    force over its mean mesh stiffness, the bearings and couplings linear."""
    n = tm.n_stages
    q = np.zeros(tm.n_dof)
    for k, cm in enumerate(tm.meshes):
        f = load_nm / tm.speeds[k] / cm.rb1
        q[2 * k], q[2 * k + 1] = f / tm.kr[2 * k], -f / tm.kr[2 * k + 1]
        delta = f / cm.tables.k_back
        q[2 * n + k + 1] = (cm.rb1 * q[2 * n + k] - q[2 * k] + q[2 * k + 1] - delta) / cm.rb2
    q[tm.um] = load_nm / tm.kc
    q[tm.ub] = q[3 * n] - load_nm / tm.speeds[-1] / tm.kc
    return q


def test_two_stage_static_te_per_mesh_is_each_mesh_alone_with_the_other_rigid():
    """Hand-worked case: at rest the input torque M1 loads stage 1; the intermediate shaft passes
    it on, so stage 2 carries M1 z2/z1 (unmodified involutes, angles inside the zones: every
    lever arm is the base radius; the angle-dependent stiffness's 1/2 k' d^2 torque is ~1e-5 of
    it).  Each mesh's static deflection must be the single pair's at that torque, its pinion at
    its own angle; the train solves all its shafts at once from a start that knows neither."""
    plain = TrainSettings(stages=TWO.stages, contact=ContactSettings(tip_relief_kind="none"))
    tm = TrainModel.from_settings(plain)
    z1, z2 = plain.stages[0].teeth_pinion, plain.stages[0].teeth_gear
    for theta in (0.05, 0.2, 0.31):
        x = tm.static_state(theta, LOAD_NM, start=_linear_start(tm, LOAD_NM))
        te = tm.mesh_deflections(x)
        th2 = tm.shaft_angles(0.0, x, 0.0, theta)[1]  # the intermediate shaft's angle at rest
        want = [tm.meshes[0].static_deflection(theta, LOAD_NM),
                tm.meshes[1].static_deflection(th2, LOAD_NM * z2 / z1)]
        np.testing.assert_allclose(te, want, rtol=1e-4)
        # the torque on stage 2 matters: at M1 its deflection would be well under half
        assert tm.meshes[1].static_deflection(th2, LOAD_NM) < 0.5 * te[1]
        gen, _ = tm.generalized_force(0.0, x, 0.0, LOAD_NM, theta)
        assert np.max(np.abs(np.delete(gen, tm.ub))) < 1e-6 * LOAD_NM


def test_train_masses_and_inertias_come_from_the_geometry():
    tm = TrainModel.from_settings(TWO)
    p1, p2 = TWO.stages[0].pair(), TWO.stages[1].pair()
    np.testing.assert_allclose(tm.masses_kg, [p1.disc_mass_kg("pinion"), p1.disc_mass_kg("gear"),
                                             p2.disc_mass_kg("pinion"), p2.disc_mass_kg("gear")])
    # the intermediate shaft carries stage 1's gear and stage 2's pinion
    assert tm.shaft_inertias_kg_m2[1] == pytest.approx(p1.disc_inertia_kg_m2("gear") + p2.disc_inertia_kg_m2("pinion"))
    np.testing.assert_allclose(tm.speeds, [1.0, 19 / 48, 19 / 48 * 23 / 41])
    assert TWO.ratio == pytest.approx(19 / 48 * 23 / 41)
    # a stage's own keys: runout as the eccentricity fault, relief per stage
    st = StageSpec(23, 41, fault="eccentricity", fault_params={"runout_um": 30.0, "member": "gear"},
                   contact={"tip_relief_um": 5.0})
    s = TrainSettings(stages=(TWO.stages[0], st))
    assert s.stage_contact(1).tip_relief_um == 5.0 and s.stage_contact(0).tip_relief_um == 16.65
    assert TrainModel.from_settings(s).ecc[1, 2] == pytest.approx(30e-6)


@pytest.mark.parametrize("cfg, key", [
    ({"stages": []}, "physics.train.stages"),
    ({"stages": [{"teeth_pinion": 19}]}, "physics.train.stages[0].teeth_gear"),
    ({"stages": [{"teeth_pinion": 19, "teeth_gear": 3}]}, "physics.train.stages[0].teeth_gear"),
    ({"stages": [{"teeth_pinion": 19, "teeth_gear": 48}, {"teeth_pinion": 20, "teeth_gear": 40,
                                                          "module_m": -1}]}, "physics.train.stages[1].module_m"),
    ({"stages": [{"teeth_pinion": 19, "teeth_gear": 48, "fault": "dent"}]}, "physics.train.stages[0].fault"),
    ({"stages": [{"teeth_pinion": 19, "teeth_gear": 48, "fault": "eccentricity"}]},
     "physics.train.stages[0].fault_params.runout_um"),
    ({"stages": [{"teeth_pinion": 19, "teeth_gear": 48, "contact": {"table_points": 8}}]},
     "physics.train.stages[0].contact.table_points"),
    ({"stages": [{"teeth_pinion": 19, "teeth_gear": 48}], "shafts": [{}]}, "physics.train.shafts"),
    ({"stages": [{"teeth_pinion": 19, "teeth_gear": 48}], "shafts": [{}, {"bearing_stiffness_n_per_m": 0}]},
     "physics.train.shafts[1].bearing_stiffness_n_per_m"),
    ({"stages": [{"teeth_pinion": 19, "teeth_gear": 48}], "gears": 2}, "physics.train.gears"),
    ({"stages": [{"teeth_pinion": 19, "teeth_gear": 48}], "mesh_damping_s": -1.0},
     "physics.train.mesh_damping_s"),
    ({"stages": [{"teeth_pinion": 19, "teeth_gear": 48, "teeth": 3}]}, "physics.train.stages[0].teeth"),
])
def test_bad_train_settings_are_one_line_errors_naming_the_key(cfg, key):
    with pytest.raises(ValueError) as err:
        TrainSettings.from_mapping(cfg)
    msg = str(err.value)
    assert msg.startswith(key) and "\n" not in msg, msg


def test_train_settings_from_a_mapping():
    s = TrainSettings.from_mapping({"stages": [{"teeth_pinion": 32, "teeth_gear": 96, "module_m": 2e-3},
                                               {"teeth_pinion": 48, "teeth_gear": 80, "module_m": 2e-3}],
                                    "contact": {"tip_relief_kind": "none"}, "drive": {"drive": "constant_torque"}})
    assert s.n_stages == 2 and len(s.shafts) == 3 and s.ratio == pytest.approx(32 / 96 * 48 / 80)
    assert s.contact.tip_relief_kind == "none" and s.drive.drive == "constant_torque"
    assert math.isclose(TrainModel.from_settings(s).speeds[-1], s.ratio, rel_tol=1e-12)


# -- the fast path --------------------------------------------------------------------------------
FS = 102400.0


def test_one_stage_train_fast_path_is_the_pair_fast_path():
    """The train's kernel on a one-stage train reproduces the single pair's kernel (runout, a gear
    tooth alignment, a missing tooth's impacts) to rounding: the same equations, the same steps."""
    from gearnet.physics.contact.fast import simulate_contact_batch
    from gearnet.physics.train.fast import simulate_train_batch

    cm = _pair_model("broken")
    tm = TrainModel.from_contact(cm)
    ecc = (1e-5, 0.2, 2e-5, 0.4)
    x0 = cm.static_state(0.3, 69.6, 5, ecc)[None]
    kw = dict(speed_rpm=1200.0, load_nm=69.6, phase_rad=[0.3], fs_hz=FS, n_steps=3000, x0=x0)
    a = simulate_contact_batch(cm, ecc=[ecc], gear_offset=5, **kw).pinion_y[0]
    b = simulate_train_batch(tm, ecc=[[ecc]], gear_offset=[5], **kw).pinion_y[0]
    assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(a))


def _rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.std(b))


def test_two_stage_fast_path_against_solve_ivp():
    """A broken tooth on the input pinion and a runout on the output gear: every bearing DOF and
    shaft of the fast path within 1e-3 (relative RMS) of LSODA at rtol 1e-10 over 8 ms."""
    from gearnet.physics.train.fast import simulate_train_batch
    from gearnet.physics.train.model import simulate_train_reference

    st = (StageSpec(19, 48, fault="broken"), StageSpec(23, 41, runout_gear_um=15.0, runout_phase_gear_rad=1.0))
    tm = TrainModel.from_settings(TrainSettings(stages=st))
    phase, n = 0.2, 820
    x0 = tm.static_state(phase, LOAD_NM)
    fast = simulate_train_batch(tm, speed_rpm=1200.0, load_nm=LOAD_NM, phase_rad=[phase], fs_hz=FS, n_steps=n,
                                x0=x0[None], states=True).states[0]
    ref = simulate_train_reference(tm, speed_rpm=1200.0, load_nm=LOAD_NM, phase_rad=phase, n_samples=n, fs_hz=FS,
                                   x0=x0, method="LSODA", rtol=1e-10)
    errs = [_rel_rms(fast[:, i], ref[:, i]) for i in range(tm.n_dof - 2)]  # motor and brake barely move
    assert max(errs) < 1e-3, errs


def test_two_stage_fast_path_on_gear_sets_with_their_deviations():
    """ISO grade-6 deviations on every gear (each tooth its own table row, the stacked rows of two
    meshes in the kernel) and each stage's own gear tooth at mesh 0: the fast path within 1e-3 of
    LSODA on every bearing DOF and shaft over 6 ms."""
    from gearnet.physics.train.fast import simulate_train_batch
    from gearnet.physics.train.model import simulate_train_reference

    tm = TrainModel.from_settings(TrainSettings(stages=TWO.stages, iso_grade=6), rng=np.random.default_rng(5))
    assert [cm.tables.row_of_gear_tooth.size for cm in tm.meshes] == [48, 41]
    phase, n, goff = 1.1, 615, [17, 30]
    x0 = tm.static_state(phase, LOAD_NM, goff)
    fast = simulate_train_batch(tm, speed_rpm=1200.0, load_nm=LOAD_NM, phase_rad=[phase], fs_hz=FS, n_steps=n,
                                x0=x0[None], states=True, gear_offset=[goff]).states[0]
    ref = simulate_train_reference(tm, speed_rpm=1200.0, load_nm=LOAD_NM, phase_rad=phase, n_samples=n, fs_hz=FS,
                                   x0=x0, method="LSODA", rtol=1e-10, gear_offset=goff)
    errs = [_rel_rms(fast[:, i], ref[:, i]) for i in range(tm.n_dof - 2)]
    assert max(errs) < 1e-3, errs
    # another alignment is another signal: the offsets reach the kernel
    other = simulate_train_batch(tm, speed_rpm=1200.0, load_nm=LOAD_NM, phase_rad=[phase], fs_hz=FS, n_steps=n,
                                 x0=x0[None], gear_offset=[[17, 31]]).pinion_y[0]
    assert _rel_rms(other, fast[:, 0]) > 1e-3


def test_two_stage_energy_balance_over_impacts():
    """E(t) - E(0) = the motor's and the brake's work - the dissipation, over a missing tooth's
    impacts on stage 2's pinion (the intermediate shaft passes the power between the meshes)."""
    from gearnet.physics.train.fast import simulate_train_batch

    st = (StageSpec(19, 48, runout_gear_um=10.0), StageSpec(23, 41, fault="broken"))
    tm = TrainModel.from_settings(TrainSettings(stages=st))
    fs, n = 4 * FS, int(0.03 * 4 * FS)
    x = simulate_train_batch(tm, speed_rpm=1200.0, load_nm=LOAD_NM, phase_rad=[0.05], fs_hz=fs, n_steps=n,
                             states=True).states[0]
    t = np.arange(n) / fs
    terms = np.array([tm.energy_terms(ti, xi, 2 * np.pi * 20.0, LOAD_NM, 0.05) for ti, xi in zip(t, x, strict=True)])
    e, p_net, p_diss = terms[:, 0], terms[:, 1] - terms[:, 2], terms[:, 2]
    work = np.concatenate([[0.0], np.cumsum(0.5 * (p_net[1:] + p_net[:-1]) / fs)])
    diss = np.sum(0.5 * (p_diss[1:] + p_diss[:-1]) / fs)
    assert diss > 0
    assert np.abs((e - e[0]) - work).max() < 1e-2 * diss


def test_healthy_two_stage_spectrum_has_its_shaft_and_mesh_orders():
    """Healthy gears with their runout (as real gears have): the input pinion's bearing force (what
    an accelerometer on the input plate picks up) shows, on the input shaft's order axis, the input
    shaft's order 1, the intermediate shaft's z1/z2, the output's z1 z3/(z2 z4), stage 1's mesh
    order z1 and stage 2's z3 z1/z2, each a peak in its own bin.  (The plain sum of every
    bearing's force would not do: each mesh pushes its two bearings equally and oppositely.)"""
    from gearnet.physics.train.fast import simulate_train_batch

    z1, z2, z3, z4 = 19, 48, 23, 41
    st = (StageSpec(z1, z2, runout_pinion_um=8.0, runout_gear_um=10.0, runout_phase_gear_rad=2.0),
          StageSpec(z3, z4, runout_pinion_um=9.0, runout_phase_pinion_rad=4.0, runout_gear_um=11.0))
    tm = TrainModel.from_settings(TrainSettings(stages=st))
    f_in = 20.0  # 1200 rpm
    revs = 48  # whole input revolutions recorded (the intermediate shaft turns 19)
    settle = int(0.25 * FS)
    n = int(round(revs / f_in * FS))
    run = simulate_train_batch(tm, speed_rpm=60 * f_in, load_nm=LOAD_NM, phase_rad=[0.0], fs_hz=FS,
                               n_steps=settle + n, record_from=settle, states=True)
    plate = tm.bearing_forces(run.states[0])[:, 0]
    spec = np.abs(np.fft.rfft((plate - plate.mean()) * np.hanning(n)))
    orders = np.fft.rfftfreq(n, 1.0 / FS) / f_in  # bins 1/revs orders apart
    for order in (1.0, z1 / z2, z1 * z3 / (z2 * z4), z1, z3 * z1 / z2):
        near = np.abs(orders - order) < 1.5 / revs
        peak = orders[near][np.argmax(spec[near])]
        assert abs(peak - order) <= 0.5 / revs, (order, peak)
        ring = (np.abs(orders - order) > 4.0 / revs) & (np.abs(orders - order) < 0.08 * order + 0.15)
        assert spec[near].max() > 10.0 * np.median(spec[ring]), order


# -- sensors on a train (item 2) ------------------------------------------------------------------
def _path(tm, weights, seed=0):
    """A one-sensor housing whose modes see each bearing by ``weights`` (N -> modal force)."""
    from gearnet.physics.sensing.acquisition import StructuralPath
    from gearnet.physics.train.record import bearing_inputs

    rng = np.random.default_rng(seed)
    k = 3
    part = (rng.uniform(0.5, 1.0, (k, 1)) * np.asarray(weights, float)[None, :]) / 2.0
    return StructuralPath(freq_hz=(2500.0, 4200.0, 6100.0), damping=(0.03, 0.04, 0.05), participation=part,
                          shapes=((1.0, -0.7, 0.5),), sensor_freq_hz=(25000.0,), sensor_damping=(0.05,),
                          inputs=bearing_inputs(tm))


def test_a_tachometer_on_any_shaft_at_any_pulse_count():
    from gearnet.physics.train.record import record_train

    tm = TrainModel.from_settings(TWO)
    fs = 25600.0
    rec = record_train(tm, _path(tm, [1, 1, 1, 1]), speed_rpm=1200.0, load_nm=LOAD_NM, fs_hz=fs, n_samples=12800,
                       tacho_shaft=1, pulses_per_rev=10)
    f_idler = 20.0 * 19 / 48
    # each interval within the shaft's torsional vibration (~1e-4 rad), their mean the set speed's
    np.testing.assert_allclose(np.diff(rec.tacho_s), 1.0 / (10 * f_idler), rtol=2e-3)
    assert (rec.tacho_s[-1] - rec.tacho_s[0]) / (rec.tacho_s.size - 1) == pytest.approx(1.0 / (10 * f_idler), rel=2e-5)
    assert rec.tacho_s[0] < 0.0 < rec.tacho_s[1] and rec.tacho_s[-2] < (12800 - 1) / fs < rec.tacho_s[-1]
    np.testing.assert_allclose(rec.shaft_hz, [20.0, f_idler, f_idler * 23 / 41])
    with pytest.raises(ValueError, match="tacho_shaft"):
        record_train(tm, _path(tm, [1, 1, 1, 1]), speed_rpm=1200.0, load_nm=LOAD_NM, fs_hz=fs, n_samples=100,
                     tacho_shaft=3)


def test_the_path_takes_every_bearing_force():
    """The recorded channel is the path's response to all four bearings' forces, composed here from
    the fast path's states (the train's bearing forces, the path, the anti-alias decimation), and
    each bearing's share of it is its own: a housing that sees only stage 2's bearings records
    another signal, not zero."""
    from gearnet.physics.sensing.acquisition import antialias_decimate, path_response
    from gearnet.physics.train.fast import simulate_train_batch
    from gearnet.physics.train.record import record_train

    tm = TrainModel.from_settings(TWO)
    fs, n, factor = 25600.0, 4096, 4
    recs = {}
    for name, w in (("all", [1, 1, 1, 1]), ("stage2", [0, 0, 1, 1])):
        path = _path(tm, w)
        rec = record_train(tm, path, speed_rpm=1200.0, load_nm=LOAD_NM, fs_hz=fs, n_samples=n, settle_s=0.05)
        recs[name] = rec.channels[0]
    pad = int(math.ceil(fs / 20.0)) + 1
    first = int(math.ceil(0.05 * fs)) + pad
    steps = (first + n + pad) * factor
    st = simulate_train_batch(tm, speed_rpm=1200.0, load_nm=LOAD_NM, phase_rad=[0.0], fs_hz=fs * factor,
                              n_steps=steps, substeps=tm.substeps_for(fs * factor), states=True).states[0]
    mine = antialias_decimate(path_response(tm.bearing_forces(st).T, _path(tm, [1, 1, 1, 1]), fs * factor),
                              factor)[0, first:first + n]
    np.testing.assert_allclose(recs["all"], mine, rtol=0, atol=1e-12 * np.abs(mine).max())
    assert 0.05 < np.std(recs["stage2"]) / np.std(recs["all"]) and _rel_rms(recs["stage2"], recs["all"]) > 0.1


def test_gear_metrics_per_shaft_on_a_simulated_train():
    """The TSA and gear metrics per shaft run on a simulated train as on the PHM 2009 recording
    (the tachometer on the input, 10 pulses per revolution): a broken tooth on stage 2's pinion (on
    the intermediate shaft) raises that shaft's FM4 far above the healthy train's, not the input
    shaft's."""
    from gearnet.features.shafts import compute_shaft_metrics, gear_train_shafts, shaft_metric_names
    from gearnet.physics.train.record import record_train

    fs, n = 25600.0, 2 * 25600
    shafts = gear_train_shafts([(19, 48), (23, 41)], ["input", "idler", "output"], 20.0, fs)
    names = shaft_metric_names(shafts)
    out = {}
    for label, stage2 in (("healthy", StageSpec(23, 41)), ("broken", StageSpec(23, 41, fault="broken"))):
        tm = TrainModel.from_settings(TrainSettings(stages=(TWO.stages[0], stage2)))
        rec = record_train(tm, _path(tm, [1, 1, 1, 1]), speed_rpm=1200.0, load_nm=LOAD_NM, fs_hz=fs, n_samples=n,
                           pulses_per_rev=10)
        m = compute_shaft_metrics(rec.channels[None], fs, shafts, pulses=[rec.tacho_s], pulses_per_rev=10)
        out[label] = dict(zip(names, m[0, 0], strict=True))
    assert out["broken"]["idler:fm4"] > 5.0 * out["healthy"]["idler:fm4"]  # measured 72.0 against 3.65
    assert out["broken"]["idler:fm4"] > 3.0 * out["broken"]["input:fm4"]  # against 11.6


def test_the_drive_holds_every_shaft_of_a_two_stage_train_at_its_speed():
    """The speed-held drive on a train (docs/physics.md, "The drive"; the pair's
    `test_mean_speed_over_a_2s_run`): after settling, each shaft's mean speed over 1 s equals the
    set speed times its own ratio r_i within 1e-5 relative, at 20 N m on the input."""
    from gearnet.physics.train.fast import simulate_train_batch

    tm = TrainModel.from_settings(TWO)
    every, n = 256, int(1.2 * FS)
    out = simulate_train_batch(tm, speed_rpm=1200.0, load_nm=LOAD_NM, phase_rad=[0.3], fs_hz=FS, n_steps=n,
                               angles=(0, every, n // every))
    u = out.angles[0]  # [count, shafts]: each shaft's angle from its nominal rotation r_i (phase + Omega t)
    i0, i1 = int(0.2 * FS) // every, n // every - 1
    omega = 2 * math.pi * 20.0
    for i, r in enumerate(tm.speeds):
        rel = (u[i1, i] - u[i0, i]) / ((i1 - i0) * every / FS) / (r * omega)
        assert abs(rel) < 1e-5, (i, rel)
