"""The generator on the default contact physics with run-to-run variability: determinism,
per-run speed in the store, one absolute noise level for all classes, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.stats

from gearnet.physics.dataset import generator as gen
from gearnet.physics.dataset.context import run_timing, simulation_context
from gearnet.physics.dataset.generator import GeneratorConfig, build_plan, generate
from gearnet.store import SignalStore

DATA = {
    "kind": "simulated", "classes": {"healthy": {}, "broken": {"loss_fraction": 0.1}},
    "segments_per_class": 4, "segment_s": 0.05, "run_s": 0.1, "fs_hz": 25600, "oversample": 4,
    "speed_rpm": 1200.0, "load_nm": 11.0, "speed_jitter": 0.02, "load_jitter": 0.1,
    "iso_grade": 6, "units_per_class": 2, "noise_snr_db": 20.0, "noise_reference_runs": 2,
    "settle_time_constants": 3.0, "n_jobs": 1, "batch_runs": 64,
}
PHYS = {"name": "light", "stiffness_points_per_rev": 7600, "gear": {}, "mesh": "contact"}


def make(data=None, physics=None, seed=5):
    return GeneratorConfig.from_config({**DATA, **(data or {})}, {**PHYS, **(physics or {})}, seed)


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("genc") / "c.h5"
    generate(make(), path, progress=False)
    return SignalStore(path)


def test_same_seed_bit_identical_any_n_jobs(tmp_path, store):
    a = tmp_path / "a.h5"
    generate(make({"n_jobs": 2}), a, progress=False)
    np.testing.assert_array_equal(SignalStore(a).read(slice(0, 8)), store.read(slice(0, 8)))


def test_stored_speed_and_tachometer_are_the_simulated_rotation(store):
    """Per segment the store keeps the realised mean pinion speed over that segment and the
    pinion's once-per-revolution pulse times, both from the simulated angle: re-derived here from
    the states of the same run at the internal rate (``u1`` at every step)."""
    from gearnet.physics.contact.fast import simulate_contact_batch

    cfg = make()
    plan = build_plan(cfg)
    run = plan[2]  # a broken run
    n_settle, pad = run_timing(cfg)
    q, seg = cfg.oversample, cfg.segment_samples
    n = n_settle + 2 * q * seg + 6000
    model = simulation_context(cfg).solver(run.label, run.unit)  # the class on this run's gear set
    x = simulate_contact_batch(model, speed_rpm=run.speed_rpm,
                               load_nm=run.load_nm, phase_rad=[run.phase_rad], fs_hz=cfg.fs_internal_hz,
                               n_steps=n, ecc=[run.ecc], gear_offset=[run.gear_offset],
                               states=True).states[0]
    t = np.arange(n) / cfg.fs_internal_hz
    theta = run.phase_rad + 2 * np.pi * run.speed_rpm / 60 * t + x[:, 2]
    rows = np.flatnonzero(store.meta("run_id") == run.run_id)
    dur = seg / cfg.fs_hz
    for j, row in enumerate(rows):
        a, b = n_settle + j * q * seg, n_settle + (j + 1) * q * seg
        realised = (theta[b] - theta[a]) / dur * 60 / (2 * np.pi)
        assert store.meta("speed_rpm")[row] == pytest.approx(realised, rel=1e-12)
        crossings = np.flatnonzero(np.diff(np.floor(theta / (2 * np.pi))) > 0)
        times = t[crossings] + (2 * np.pi * np.floor(theta[crossings + 1] / (2 * np.pi)) - theta[crossings]) / (
            theta[crossings + 1] - theta[crossings]) / cfg.fs_internal_hz - t[a]
        pulses = store.ragged("tacho_s", [row])[0]
        inside = times[(times >= 0) & (times < dur)]
        # the pulses in the segment (the store interpolates the angle between output-rate samples,
        # every 4th step: a few ns with the mesh-rate motion of grade-6 deviations, 1e-6 rad)
        np.testing.assert_allclose(pulses[1:-1], inside, atol=1e-8)
        assert pulses[0] < 0 <= pulses[1] and pulses[-2] < dur <= pulses[-1]  # and one either side
    assert store.attrs["tacho_pulses_per_rev"] == 1 and store.attrs["tacho_shaft"] == "pinion"


def test_variability_and_stored_speed(store):
    plan = build_plan(make())
    speeds = store.meta("speed_rpm")
    # the store's speed_rpm is the realised pinion speed of each segment (2 segments per run):
    # the run's set speed, held by the drive, up to the within-run fluctuation (runout at 1x;
    # 1.06e-4 at most with the 16.65 µm relief at 11 N m, the drive's 20 Hz loop correcting it)
    np.testing.assert_allclose(speeds, np.repeat([r.speed_rpm for r in plan], 2), rtol=2e-4)
    assert len(set(speeds)) == 8 and np.all(np.abs(speeds / 1200 - 1) <= 0.0201)
    # segments are not a whole number of revolutions
    revs = speeds / 60 * 0.05
    assert np.all(np.abs(revs - np.round(revs)) > 1e-4)
    ecc = np.array([r.ecc for r in plan])
    assert np.all(ecc[:, 0] <= 0.5 * 21.4e-6) and np.all(ecc[:, 2] <= 0.5 * 28.1e-6)
    assert len(set(ecc[:, 0])) == 4
    x = store.read(slice(0, 8))[:, 0].astype(float)
    rms = np.sqrt(np.mean(x**2, axis=1))
    kurt = scipy.stats.kurtosis(x, axis=1, fisher=False)
    for lab in (0, 1):
        m = store.labels == lab
        assert rms[m].std() > 0 and kurt[m].std() > 0


def test_noise_one_absolute_level_from_healthy(store):
    cfg = make()
    plan = build_plan(cfg)
    level = store.attrs["noise_rms_m_per_s2"]
    ref = store.attrs["noise_reference_rms_m_per_s2"]
    assert level == pytest.approx(ref / 10.0, rel=1e-12)  # 20 dB
    clean = gen.simulate_runs(cfg, plan[:2], 0.0)
    assert ref == pytest.approx(np.sqrt(np.mean(np.concatenate(clean).astype(float) ** 2)), rel=1e-6)
    # every class gets noise of that level: stored - clean for a broken run
    noisy = store.read(np.flatnonzero(store.labels == 1)[:2])
    clean_b = gen.simulate_runs(cfg, [plan[2]], 0.0)[0]
    resid = (noisy - clean_b).astype(float)
    assert np.sqrt(np.mean(resid**2)) == pytest.approx(level, rel=0.05)


@pytest.mark.parametrize(("data", "physics", "match"), [
    ({"classes": {"broken": {}}}, None, "noise_snr_db.*healthy reference"),
    ({"classes": {"broken": {"loss_fraction": 2.0}}, "noise_snr_db": None}, None, "loss_fraction"),
    (None, {"backlash_um": -1.0}, "physics.backlash_um"),
    (None, {"tip_relief_um": -0.5}, "physics.tip_relief_um"),
    (None, {"tip_relief_length": 1.5}, "physics.tip_relief_length"),
    (None, {"design_load_nm": -5.0}, r"physics.design_load_nm = -5.*the pinion torque the pair is rated for"),
    ({"profile_systematic_share": 1.5}, None, r"data.profile_systematic_share = 1.5.*drawn once per gear"),
    ({"iso_grade": 20}, None, r"data.iso_grade = 20: expected an ISO 1328-1 accuracy grade, an integer 0..12"),
    ({"runout_iso_grade": 6}, None, "data.runout_iso_grade = 6: replaced by data.iso_grade"),
    ({"units_per_class": 3}, None, r"data.units_per_class = 3: a class has only 2 run\(s\)"),
    ({"units_per_class": 1, "protocol": "unit"}, None,
     "data.units_per_class = 1 with data.protocol=unit.*expected data.units_per_class >= 2"),
    ({"units_per_class": 0}, None, "data.units_per_class = 0: expected an integer >= 1"),
    (None, {"mesh": "linear", "tip_relief_kind": "none"}, "data.iso_grade = 6 needs physics.mesh=contact"),
    ({"classes": {"healthy": {}, "wear": {"depth_m": 0.6e-3}}}, None,
     r"data.classes.wear.depth_m = 0.0006 m is deeper than the pinion's hardened case "
     r"\(physics.case_depth_m = 0.00048 m\)"),
    ({"classes": {"healthy": {}, "chipped": {"height_m": 6e-3}}}, None,
     r"data.classes.chipped: ChippedTooth.height_m = 0.006 m: expected a value in \[0, 0.00515"),
])
def test_bad_input_names_the_key(data, physics, match):
    with pytest.raises(ValueError, match=match):
        make(data, physics)


def test_noise_level_given_without_healthy():
    cfg = make({"classes": {"broken": {}}, "noise_rms_m_per_s2": 0.5})
    assert gen.noise_level(cfg, build_plan(cfg)) == (0.5, None)


def _kept_share(x_angle: np.ndarray, samples_per_rev: int) -> float:
    rev = x_angle.reshape(-1, samples_per_rev)
    return float(1.0 - (rev - rev.mean(0)).var() / rev.var())


@pytest.mark.parametrize("jitter", [False, True])
def test_a_2s_healthy_run_is_periodic_at_its_stored_speed_and_pulses(tmp_path, jitter):
    """Noise-free, perfect gears (no runout), 2 s healthy run: the synchronous average keeps
    >= 98 % of the variance at the stored speed (the constant-torque model, which coasts down,
    kept ~1 %); with speed and load jitter on, the same with the tachometer pulses."""
    import torch

    from gearnet.features.angle import resample_to_angle
    from gearnet.features.tacho import (
        pulse_angle_positions,
        resample_at_positions,
        window_revolutions,
    )

    data = {"classes": {"healthy": {}}, "segments_per_class": 1, "segment_s": 2.0, "run_s": 2.0,
            "iso_grade": None, "units_per_class": 1, "noise_snr_db": None,
            "settle_time_constants": 7.0}
    if not jitter:
        data.update(speed_jitter=0.0, load_jitter=0.0)
    path = tmp_path / "p.h5"
    generate(make(data), path, progress=False)
    s = SignalStore(path)
    x = torch.from_numpy(s.read([0]).astype(np.float64))
    n = x.shape[-1]
    if not jitter:
        hz = float(s.meta("speed_rpm")[0]) / 60
        assert hz * 60 == pytest.approx(1200.0, rel=1e-5)
        revs = int(n * hz / s.fs_hz)
        xa = resample_to_angle(x, s.fs_hz, hz, 2048, revs).numpy().reshape(-1)
    else:
        pulses = s.ragged("tacho_s", [0])[0]
        revs = window_revolutions(pulses, n, s.fs_hz)
        pos = torch.from_numpy(pulse_angle_positions(pulses, s.fs_hz, 1, 2048, revs))[None]
        xa = resample_at_positions(x, pos).numpy().reshape(-1)
        assert abs(s.meta("speed_rpm")[0] / 1200 - 1) > 1e-3  # a jittered speed
    assert revs >= 39
    assert _kept_share(xa, 2048) >= 0.98


def test_a_break_inside_the_relieved_band_is_invisible_at_the_test_load(tmp_path):
    """11 N m, 5 µm long linear relief: a 10 % height loss removes only relieved flank that
    carries no load (relief at the break line 3.84 µm against ~0.6 µm of deflection), so broken
    over healthy RMS and kurtosis lie in 0.8-1.25 (the relief lost over the whole flank gave
    kurtosis 10x and RMS 1.26x)."""
    data = {"classes": {"healthy": {}, "broken": {"loss_fraction": 0.1, "loss_mode": "height"}},
            "segments_per_class": 1, "segment_s": 0.25, "run_s": 0.25, "speed_jitter": 0.0,
            "load_jitter": 0.0, "iso_grade": None, "units_per_class": 1, "noise_snr_db": None}
    path = tmp_path / "b.h5"
    generate(make(data, {"tip_relief_um": 5.0}), path, progress=False)
    x = SignalStore(path).read([0, 1])[:, 0].astype(float)
    rms = np.sqrt(np.mean(x**2, axis=1))
    kurt = scipy.stats.kurtosis(x, axis=1, fisher=False)
    assert 0.8 <= rms[1] / rms[0] <= 1.25
    assert 0.8 <= kurt[1] / kurt[0] <= 1.25


def test_the_drive_setting_reaches_the_simulation():
    """Two configurations that differ only in physics.drive give different runs in one process
    (the per-process model cache is keyed on the drive too)."""
    data = {"classes": {"healthy": {}}, "segments_per_class": 1, "segment_s": 0.05, "run_s": 0.05,
            "noise_snr_db": None, "units_per_class": 1, "protocol": "run"}
    a, b = make(data), make(data, {"drive": "constant_torque"})
    ra = gen.simulate_runs(a, build_plan(a)[:1], 0.0, True)[0]
    rb = gen.simulate_runs(b, build_plan(b)[:1], 0.0, True)[0]
    assert not np.array_equal(ra.signals, rb.signals)
    assert ra.speed_rpm[0] != rb.speed_rpm[0]


def test_default_healthy_statistics_lie_in_the_targets(tmp_path):
    """The default dataset's healthy class at the default load (69.6 N m, the designed relief,
    grade-6 gear sets, 20 dB): mean kurtosis within 2.5-6 and mean crest factor within 3-6 of the
    0.1 s segments (scipy.stats.kurtosis, Pearson's), over two gear sets of one run each.  The
    full default dataset gives 4.15 and 3.71 (docs/physics.md, "Comparison with the rig")."""
    from gearnet.config import compose, simulation_settings

    data, physics, seed = simulation_settings(compose(["~data.classes", "+data.classes={healthy:{}}",
                                                       "data.segments_per_class=26", "data.units_per_class=2",
                                                       "data.noise_reference_runs=2", "data.n_jobs=1"]))
    cfg = GeneratorConfig.from_config(data, physics, seed)
    assert cfg.load_nm == 69.6 and cfg.contact.tip_relief_um == 16.65
    path = tmp_path / "h.h5"
    generate(cfg, path, progress=False)
    s = SignalStore(path)
    x = s.read(slice(0, len(s)))[:, 0].astype(float)
    kurt = scipy.stats.kurtosis(x, axis=1, fisher=False)
    crest = np.abs(x).max(axis=1) / np.sqrt(np.mean(x**2, axis=1))
    assert np.unique(s.meta("unit_id")).size == 2
    assert 2.5 <= kurt.mean() <= 6.0, kurt.mean()
    assert 3.0 <= crest.mean() <= 6.0, crest.mean()
