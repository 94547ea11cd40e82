"""The sensor's view in the generator: any output rate, masses from the geometry, housing
channels through the path, and background levels in the store.

- an output rate below the former 24.8 kHz floor: at 12.8 kHz (internal 102.4 kHz, the same
  dynamics as at 25.6 kHz) the recorded band equals the 25.6 kHz recording resampled by scipy;
- masses and inertias derived from the geometry are the solid steel discs computed by hand;
- with ``data.sensors`` the pinion channel is the one recorded without sensors, every housing
  channel is the bearings' forces (from the fast path's own states) through the path, and a
  background level set relative to the healthy reference is measured back in the store.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.signal

from gearnet.physics.dataset.context import run_timing
from gearnet.physics.dataset.generator import (
    GeneratorConfig,
    build_plan,
    generate,
    simulate_runs,
)
from gearnet.physics.sensing.acquisition import (
    antialias_decimate,
    design_antialias_fir,
    path_response,
)
from gearnet.physics.sensing.sensors import BEARING_DOFS, bearing_forces
from gearnet.store import SignalStore

DATA = {
    "kind": "simulated", "classes": {"healthy": {}}, "segments_per_class": 2, "segment_s": 0.05,
    "run_s": 0.1, "fs_hz": 25600, "oversample": 4, "speed_rpm": 1200.0, "load_nm": 11.0,
    "speed_jitter": 0.0, "load_jitter": 0.0, "noise_snr_db": None, "settle_time_constants": 7.0,
    "n_jobs": 1, "batch_runs": 64,
}
PHYS = {"name": "light", "stiffness_points_per_rev": 7600, "substeps": 1, "gear": {}}
SENSORS = {"names": ["a1", "a2"], "ranges": {"n_modes": 4, "freq_hz": [1500.0, 6000.0],
                                              "damping": [0.03, 0.05]}}


def make(data=None, physics=None, seed=5):
    return GeneratorConfig.from_config({**DATA, **(data or {})}, {**PHYS, **(physics or {})}, seed)


def test_any_output_rate_is_the_same_band_of_the_same_dynamics():
    fast = make()
    slow = make({"fs_hz": 12800, "oversample": None})
    assert slow.oversample == 8 and slow.fs_internal_hz == fast.fs_internal_hz
    runs = build_plan(fast)[:1]
    x25 = simulate_runs(fast, runs)[0].reshape(-1).astype(float)
    x12 = simulate_runs(slow, runs)[0].reshape(-1).astype(float)
    assert x12.size * 2 == x25.size
    # both start at their own settle step (a multiple of their factor): align on the 25.6 kHz grid
    shift = (run_timing(slow)[0] - run_timing(fast)[0]) // 4
    ref = scipy.signal.resample_poly(x25, 1, 2)  # scipy's own anti-alias filter, not gearnet's
    cut = 64  # the FIR transients at the ends of the 25.6 kHz record
    ref = ref[cut + shift // 2: ref.size - cut]
    x12 = x12[cut: cut + ref.size]
    f = np.fft.rfftfreq(x12.size, 1 / 12800)
    band = (f > 100) & (f < 0.7 * 12800 / 2.56)  # inside both filters' pass bands
    a, b = np.fft.rfft(x12 * np.hanning(x12.size)), np.fft.rfft(ref * np.hanning(ref.size))
    err = np.sqrt(np.sum(np.abs(a - b)[band] ** 2) / np.sum(np.abs(b)[band] ** 2))
    assert err < 2e-3  # (with the 25.6 kHz filter's taps at q = 8, the former cache bug: 0.40)


def test_masses_and_inertias_from_the_geometry_are_solid_steel_discs():
    gear = {"teeth_pinion": 32, "teeth_gear": 80, "module_m": 1.5e-3, "face_width_m": 0.0127}
    cfg = make({"oversample": None}, {"gear": gear, "mass_pinion_kg": None, "mass_gear_kg": None,
                        "inertia_pinion_kg_m2": None, "inertia_gear_kg_m2": None,
                        "stiffness_points_per_rev": 12800})
    r1, r2 = 0.024, 0.060  # pitch radii m z / 2
    m1 = 7850 * math.pi * r1**2 * 0.0127
    m2 = 7850 * math.pi * r2**2 * 0.0127
    assert cfg.physics.mass_pinion_kg == pytest.approx(m1, rel=1e-12)   # 0.1804 kg
    assert cfg.physics.mass_gear_kg == pytest.approx(m2, rel=1e-12)     # 1.128 kg
    assert cfg.physics.inertia_pinion_kg_m2 == pytest.approx(0.5 * m1 * r1**2, rel=1e-12)
    assert cfg.physics.inertia_gear_kg_m2 == pytest.approx(0.5 * m2 * r2**2, rel=1e-12)
    # given values stay as given; another density scales all four
    assert make().physics.mass_pinion_kg == 0.96
    alu = make({"oversample": None}, {"gear": gear, "mass_pinion_kg": None, "density_kg_per_m3": 2700.0,
                                      "stiffness_points_per_rev": 12800})
    # lighter gears, stiffer modes: the internal rate follows (>= 10 samples per period)
    assert cfg.fs_internal_hz >= 10 * cfg.highest_mode_hz() and cfg.oversample == 7
    assert alu.physics.mass_pinion_kg == pytest.approx(m1 * 2700 / 7850, rel=1e-12)
    with pytest.raises(ValueError, match="density_kg_per_m3"):
        make(physics={"mass_pinion_kg": None, "density_kg_per_m3": -1.0})


@pytest.fixture(scope="module")
def sensor_stores(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sensors")
    plain, seen = tmp / "plain.h5", tmp / "seen.h5"
    generate(make(), plain, progress=False)
    cfg = make({"sensors": SENSORS})
    generate(cfg, seen, progress=False)
    return SignalStore(plain), SignalStore(seen), cfg


def test_pinion_channel_is_kept_and_housing_channels_are_the_path_of_the_bearing_forces(sensor_stores):
    plain, seen, cfg = sensor_stores
    assert seen.channel_names == ["pinion_accel_y_m_per_s2", "a1", "a2"]
    xs, xp = seen.read(np.arange(len(seen))), plain.read(np.arange(len(plain)))
    np.testing.assert_array_equal(xs[:, 0], xp[:, 0])
    # the housing channels from the fast path's own states, through the path, by hand
    from gearnet.physics.contact.fast import simulate_contact_batch
    run = build_plan(cfg)[0]
    n_settle, _ = run_timing(cfg)
    q, seg = cfg.oversample, cfg.segment_samples
    n_out = run.n_segments * seg
    sim = simulate_contact_batch(cfg.contact_models()[0], speed_rpm=[run.speed_rpm],
                                 load_nm=[run.load_nm], phase_rad=[run.phase_rad],
                                 fs_hz=cfg.fs_internal_hz, n_steps=n_settle + q * n_out + 400,
                                 ecc=[run.ecc], states=True)
    states = sim.states[0][:, list(BEARING_DOFS)]
    forces = bearing_forces(states, cfg.physics.bearing_stiffness_n_per_m,
                            cfg.physics.bearing_damping_n_s_per_m)
    np.testing.assert_allclose(forces[0, :10], cfg.physics.bearing_stiffness_n_per_m * states[:10, 0]
                               + cfg.physics.bearing_damping_n_s_per_m * states[:10, 2])
    # remount off (default): the installation's path as drawn
    acc = path_response(forces, cfg.installation(), cfg.fs_internal_hz)
    want = antialias_decimate(acc, q, design_antialias_fir(q))[:, n_settle // q: n_settle // q + n_out]
    got = xs[seen.run_ids == run.run_id][:, 1:].transpose(1, 0, 2).reshape(2, -1)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5 * np.abs(want).max())
    # the mesh shows through the path: the 380 Hz mesh line is there at every sensor
    f = np.fft.rfftfreq(n_out, 1 / cfg.fs_hz)
    spec = np.abs(np.fft.rfft(got, axis=-1))
    near = np.abs(f - 380.0) < 15
    assert np.all(spec[:, near].max(axis=1) > 10 * np.median(spec[:, (f > 100) & (f < 5000)], axis=1))


def test_background_levels_set_relative_to_the_healthy_reference_are_measured_back(tmp_path):
    sensors = {**SENSORS, "background": {"relative": True, "broadband_rms": [0.0, 0.0],
                                         "lines": [{"shaft": "pinion", "order": 1, "rms": [0.5, 2.0]}]},
               "gain": [1.0, 3.0], "units": "V"}
    cfg = make({"sensors": sensors, "segments_per_class": 4})
    path = tmp_path / "bg.h5"
    generate(cfg, path, progress=False)
    s = SignalStore(path)
    ref = np.asarray(json.loads(s.attrs["sensor_reference_rms_m_per_s2"]), dtype=float)
    x = s.read(np.arange(len(s))).astype(float)
    speed_hz = float(np.mean(s.meta("speed_rpm"))) / 60.0
    t = np.arange(x.shape[-1]) / s.fs_hz
    basis = np.stack([np.cos(2 * np.pi * speed_hz * t), np.sin(2 * np.pi * speed_hz * t)], 1)
    for c, (rel, gain) in enumerate(zip([0.5, 2.0], [1.0, 3.0], strict=True)):
        seg = x[:, 1 + c]
        coef = np.linalg.lstsq(basis, seg.T, rcond=None)[0]
        line_rms = np.hypot(*coef) / math.sqrt(2)  # per segment
        # the gear signal at 20 Hz is ~0 through a housing: the line is what is there
        assert np.allclose(line_rms, rel * ref[1 + c] * gain, rtol=0.02)
    assert s.attrs["units"] == "V"


def test_sensor_settings_errors_name_the_key():
    with pytest.raises(ValueError, match="data.sensors: unknown key"):
        make({"sensors": {"names": ["a1"], "colour": 1}})
    with pytest.raises(ValueError, match="data.sensors.names"):
        make({"sensors": {"names": []}})
    with pytest.raises(ValueError, match="one per sensor"):
        make({"sensors": {"names": ["a1", "a2"], "gain": [1.0]}})
    with pytest.raises(ValueError, match="Nyquist"):
        make({"sensors": {"names": ["a1"], "ranges": {"sensor_freq_hz": [60000.0, 70000.0]}}})
    with pytest.raises(ValueError, match="healthy class"):
        make({"classes": {"broken": {}}, "sensors": {"names": ["a1"], "background": {"broadband_rms": [1.0]}}})
