"""Dataset generator: plan, determinism, store contents, physics sanity, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gearnet.physics.dataset import generator as gen
from gearnet.physics.dataset.generator import GeneratorConfig, build_plan, generate
from gearnet.store import SignalStore

DATA = {
    "kind": "simulated", "classes": {n: {} for n in ("healthy", "broken", "crack", "chipped", "pitting", "wear")},
    "segments_per_class": 4, "segment_s": 0.1, "run_s": 0.2, "fs_hz": 25600, "oversample": 4,
    "speed_rpm": 1200.0, "load_nm": 11.0, "speed_jitter": 0.0, "load_jitter": 0.0,
    "noise_snr_db": None, "settle_time_constants": 7.0, "n_jobs": 1, "batch_runs": 64,
}
# the linear mesh (the paper's model, data=simulated_ideal); the contact model: tests/test_contact.py
PHYS = {"name": "light", "stiffness_points_per_rev": 7600, "substeps": 1, "gear": {}, "mesh": "linear",
        "tip_relief_kind": "none"}


def make(data=None, physics=None, seed=3):
    return GeneratorConfig.from_config({**DATA, **(data or {})}, {**PHYS, **(physics or {})}, seed)


@pytest.fixture(scope="module")
def small_store(tmp_path_factory):
    path = tmp_path_factory.mktemp("gen") / "small.h5"
    generate(make(), path, progress=False)
    return SignalStore(path)


def test_store_layout_and_plan(small_store):
    s = small_store
    assert s.fs_hz == 25600 and s.segment_samples == 2560
    assert s.class_names == ["healthy", "broken", "crack", "chipped", "pitting", "wear"]
    assert s.attrs["kind"] == "simulated" and s.attrs["seed"] == 3
    assert "segments_per_class" in s.attrs["config_yaml"] and s.attrs["gearnet_version"]
    assert len(s) == 24
    np.testing.assert_array_equal(np.bincount(s.labels), [4] * 6)
    # 2 segments per run, contiguous within the run
    runs = s.run_ids
    assert len(np.unique(runs)) == 12
    np.testing.assert_array_equal(s.meta("start_sample"), np.tile([0, 2560], 12))
    severity = json.loads(s.meta("severity")[s.labels.tolist().index(2)])
    assert severity == {"depth_m": 0.00234, "angle_rad": pytest.approx(np.pi / 4)}
    assert set(s.meta("speed_rpm")) == {1200.0} and set(s.meta("load_nm")) == {11.0}
    # consecutive segments of a run join continuously (no gap): last/first samples close
    x = s.read(slice(0, 2))[:, 0]
    step = np.abs(np.diff(x[0])).max()
    assert abs(x[1, 0] - x[0, -1]) <= 1.5 * step


def test_same_seed_bit_identical_any_n_jobs(tmp_path, small_store):
    a = tmp_path / "a.h5"
    generate(make({"n_jobs": 2}), a, progress=False)
    np.testing.assert_array_equal(SignalStore(a).read(slice(0, 24)), small_store.read(slice(0, 24)))
    b = tmp_path / "b.h5"
    generate(make(seed=4), b, progress=False)
    assert not np.array_equal(SignalStore(b).read(slice(0, 24)), small_store.read(slice(0, 24)))


def test_plan_seeds_jitter_and_counts():
    cfg = make({"segments_per_class": 5, "speed_jitter": 0.05, "load_jitter": 0.1})
    plan = build_plan(cfg)
    assert [r.n_segments for r in plan if r.label == 0] == [2, 2, 1]
    speeds = np.array([r.speed_rpm for r in plan])
    loads = np.array([r.load_nm for r in plan])
    assert np.all(np.abs(speeds / 1200 - 1) <= 0.05) and len(set(speeds)) == len(plan)
    assert np.all(np.abs(loads / 11 - 1) <= 0.1)
    assert [r.phase_rad for r in build_plan(cfg)] == [r.phase_rad for r in plan]


def test_noise_snr(tmp_path):
    cfg = make({"noise_snr_db": 10.0, "classes": {"healthy": {}}, "segments_per_class": 2})
    clean = make({"classes": {"healthy": {}}, "segments_per_class": 2})
    plan = build_plan(cfg)
    noisy = gen.simulate_runs(cfg, plan)[0]
    ref = gen.simulate_runs(clean, build_plan(clean))[0]
    snr = 10 * np.log10(np.mean(ref.astype(float) ** 2) / np.mean((noisy - ref).astype(float) ** 2))
    assert snr == pytest.approx(10.0, abs=0.3)


def _segments(small_store, label):
    idx = np.flatnonzero(small_store.labels == label)
    return small_store.read(idx)[:, 0].astype(np.float64)


def test_healthy_spectrum_at_mesh_harmonics(small_store):
    x = _segments(small_store, 0)[0]
    fs = small_store.fs_hz
    spec = np.abs(np.fft.rfft(x))
    f = np.fft.rfftfreq(x.size, 1 / fs)
    f_mesh = 19 * 1200 / 60
    df = fs / x.size
    # the strongest lines are all mesh harmonics n * z1 * f_shaft, each within one bin
    top = f[np.argsort(spec)[-15:]]
    assert np.all(np.abs(top / f_mesh - np.round(top / f_mesh)) * f_mesh <= df)
    # the fundamental is a spectral peak within one bin of z1 * f_shaft
    i = int(np.argmin(np.abs(f - f_mesh)))
    j = i - 1 + int(np.argmax(spec[i - 1:i + 2]))
    assert abs(f[j] - f_mesh) <= df and spec[j] > spec[j - 3] and spec[j] > spec[j + 3]


def test_broken_envelope_shows_shaft_frequency(small_store):
    import scipy.signal

    def env_spec(x):
        e = np.abs(scipy.signal.hilbert(x))
        e = e - e.mean()
        return np.abs(np.fft.rfft(e * np.hanning(e.size)))

    fs = small_store.fs_hz
    xb = np.concatenate(_segments(small_store, 1)[:2])  # 0.2 s of one run
    xh = np.concatenate(_segments(small_store, 0)[:2])
    f = np.fft.rfftfreq(xb.size, 1 / fs)
    i20 = np.argmin(np.abs(f - 20.0))
    low = (f > 2) & (f < 300)
    sb, sh = env_spec(xb), env_spec(xh)
    # broken: one impact per revolution, the shaft line dominates the envelope spectrum
    assert np.argmax(sb[low]) == np.argmax(np.where(low, np.abs(f - 20.0) < 1.0, False)[low])
    off = low & (np.abs(f / 20.0 - np.round(f / 20.0)) > 0.3)  # between shaft harmonics
    assert sb[i20] > sb[off].max()  # above everything between the shaft harmonics
    # healthy: nothing of note at f_shaft (the fixed-step solver leaves a trace of aliased mesh
    # harmonics there, < 1 % of its envelope spectrum, docs/physics.md)
    assert sh[i20] < 0.01 * sh.max()
    assert sb[i20] > 1000 * sh[i20]
    # noise-free, the healthy shaft line is a numerical trace only: measured 8e-6 of the
    # strongest envelope line (point-sampled y1'' before the triangle-averaged output: 4e-3)
    assert sh[i20] < 1e-4 * sh.max()


def test_envelope_at_shaft_frequency_vs_noise_floor():
    """Issue: the broken case's envelope spectrum shows f_shaft, the healthy case does not rise
    above its noise floor there.  White measurement noise at 60 dB SNR (far cleaner than an
    accelerometer); envelope spectra of 16 runs x 0.2 s averaged; floor = median of the bins
    between shaft harmonics within 300 Hz."""
    import scipy.signal

    cfg = make({"classes": {"healthy": {}, "broken": {}}, "segments_per_class": 32,
                "noise_snr_db": 60.0}, seed=11)
    plan = build_plan(cfg)
    level = {}
    for label in (0, 1):
        sigs = gen.simulate_runs(cfg, [r for r in plan if r.label == label])
        x = np.stack([s.reshape(-1) for s in sigs]).astype(np.float64)  # [16, 5120]
        e = np.abs(scipy.signal.hilbert(x, axis=-1))
        e -= e.mean(axis=-1, keepdims=True)
        spec = np.abs(np.fft.rfft(e * np.hanning(e.shape[-1]), axis=-1)).mean(axis=0)
        f = np.fft.rfftfreq(x.shape[-1], 1 / cfg.fs_hz)
        off = (np.abs(f - 20.0) <= 300.0) & (np.abs(f / 20.0 - np.round(f / 20.0)) > 0.3)
        level[label] = 20 * np.log10(spec[np.argmin(np.abs(f - 20.0))] / np.median(spec[off]))
    # measured: healthy -0.5 ... +0.3 dB (seeds 3-5, 8 runs; +37 dB with the point-sampled
    # output), broken +78 dB
    assert abs(level[0]) < 6.0
    assert level[1] > 40.0


def test_faults_depart_only_around_faulty_tooth():
    from gearnet.physics import FAULT_NAMES, mesh_stiffness
    from gearnet.physics.dynamics.fast import FastSolver
    from gearnet.physics.dynamics.model import GearboxModel, StiffnessTable

    model = GearboxModel()
    fs_int = 102400.0
    solver = FastSolver(model, fs_int, 1.2e9)
    n_rev = int(fs_int / 20)
    rec0 = int(np.ceil(model.settling_time_s(8.86e8) * fs_int / n_rev)) * n_rev
    theta = (np.arange(n_rev) * 2 * np.pi / n_rev)
    sig = {}
    for f in FAULT_NAMES:
        t = StiffnessTable.from_curve(mesh_stiffness(f, points_per_rev=7600))
        sig[f] = solver.simulate(t, speed_rpm=1200.0, load_nm=11.0, phase_rad=[0.0],
                                 n_steps=rec0 + n_rev, record_from=rec0).accel[0]
    rms = {}
    for f in FAULT_NAMES[1:]:
        d = sig[f] - sig["healthy"]
        rms[f] = np.sqrt(np.mean(d**2))
        mesh = np.bincount((theta // (2 * np.pi / 19)).astype(int), weights=d**2, minlength=19) / np.sum(d**2)
        if f == "wear":  # every tooth: each mesh period carries ~1/19 of the departure
            assert np.all((mesh > 0.5 / 19) & (mesh < 2 / 19))
        else:  # faulty tooth in contact from 0 to 31 deg (0.55 rad), + decay of the response
            assert np.sum(d[theta < 1.0] ** 2) / np.sum(d**2) > 0.99
    assert max(rms, key=rms.get) == "broken"


@pytest.mark.parametrize(("data", "physics", "match"), [
    ({"classes": {"healthy": {}, "spalled": {}}}, None, "spalled.*healthy, broken, crack"),
    ({"fs_hz": 12800}, None, "oversample = 4 gives an internal rate of 51200 Hz.*oversample >= 8"),
    ({"segment_s": 0.5, "run_s": 0.2}, None, "segment_s = 0.5 s is longer than a run"),
    ({"speed_rpm": -1200.0}, None, "speed_rpm = -1200"),
    ({"load_nm": -1.0}, None, "load_nm = -1"),
    ({"load_nm": float("nan")}, None, "load_nm"),
    (None, {"bearing_damping_n_s_per_m": float("inf")}, "bearing_damping_n_s_per_m"),
    (None, {"mass_gear": 1.0}, "unknown parameter"),
    ({"classes": {"crack": {"depth_m": 0.01}}}, None, "classes.crack"),
])
def test_bad_input(data, physics, match):
    with pytest.raises(ValueError, match=match):
        make(data, physics)


def test_no_partial_file_on_interrupt(tmp_path, monkeypatch):
    path = tmp_path / "x.h5"
    calls = {"n": 0}
    real = gen.simulate_runs

    def boom(cfg, runs, *rest):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(cfg, runs, *rest)

    monkeypatch.setattr(gen, "simulate_runs", boom)
    with pytest.raises(KeyboardInterrupt):
        generate(make(), path, progress=False)
    assert list(tmp_path.iterdir()) == []
    path.write_bytes(b"old")
    monkeypatch.setattr(gen, "simulate_runs", real)
    with pytest.raises(FileExistsError):
        generate(make(), path, progress=False)
    assert path.read_bytes() == b"old"


def test_jittered_speeds_snap_to_whole_steps_per_revolution():
    cfg = make({"segments_per_class": 6, "speed_jitter": 0.05})
    plan = build_plan(cfg)
    # the same draws, by hand: class child, run grandchild, phase then speed
    raw = []
    for class_ss in np.random.SeedSequence(3).spawn(6):
        for run_ss in class_ss.spawn(3):
            rng = np.random.default_rng(run_ss)
            rng.uniform(0.0, 2 * np.pi)
            raw.append(1200.0 * (1.0 + 0.05 * rng.uniform(-1.0, 1.0)))
    speeds = np.array([r.speed_rpm for r in plan])
    steps = 102400.0 * 60.0 / speeds
    np.testing.assert_allclose(steps, np.round(steps), rtol=0, atol=1e-6)
    assert np.all(np.abs(speeds / np.array(raw) - 1) <= 0.5 / steps + 1e-12)
    assert np.abs(speeds / np.array(raw) - 1).max() > 0  # it did move them
    # the nominal speed is not snapped (1100 rpm: 5585.45 steps per revolution)
    assert {r.speed_rpm for r in build_plan(make({"speed_rpm": 1100.0}))} == {1100.0}
    # and the snapped runs take the periodic path: same signal as forced lock-step
    from gearnet.physics.dynamics.fast import FastSolver

    run = plan[0]
    solver = FastSolver(cfg.model(), cfg.fs_internal_hz, 1.2e9)
    kw = dict(speed_rpm=run.speed_rpm, load_nm=11.0, phase_rad=[run.phase_rad], n_steps=12000)
    a = solver.simulate(cfg.tables()[0], method="periodic", **kw).accel
    b = solver.simulate(cfg.tables()[0], method="lockstep", **kw).accel
    assert np.abs(a - b).max() < 1e-9 * np.abs(b).max()
