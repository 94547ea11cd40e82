"""Twin calibration against a synthetic recording whose parameters are known, and on the real one.

The synthetic recording: four channels at an unknown rate, a shaft of period P = 517.3 samples
carrying a 27-tooth gear (mesh harmonics 1-4, amplitude-modulated once per revolution: the
sidebands), shaft-order lines 1x-5x, the 63-tooth mate's shaft line (order 27/63, so the signal
repeats every 7 revolutions) and broadband through a known two-mode path.  Checked: the period
(so the rate from a shaft speed) and the mesh order, the mate, the envelope's modes, the line
levels, the level solve's closed form, the mesh-share method on a known mixture, and the whole
`gearnet twin calibrate` -> `gearnet simulate --config` chain.  On the real SpectraQuest
recording (skipped when absent): rate 430.2 x 30 Hz and mesh order 32 within 0.5 %.
"""

from __future__ import annotations

import math
import pathlib

import numpy as np
import pytest
import yaml

from gearnet.physics.sensing.acquisition import StructuralPath
from gearnet.physics.sensing.background import broadband
from gearnet.physics.twin.calibration import (
    estimate_speed,
    line_levels,
    repeat_revolutions,
    solve_levels,
)
from gearnet.physics.twin.envelope import fit_envelope
from gearnet.physics.twin.healthy_stats import mesh_share, window_indicators

P, Z, Z2 = 517.3, 27, 63
FS = 25_000.0  # what the synthetic "recorder" ran at: only the tests know it
SQ = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "spectraquest-gfd"
LINES = {1: 0.30, 2: 0.20, 3: 0.15, 4: 0.10, 5: 0.08}


def synthetic(n=120_000, seed=0, channels=4, bb_rms=0.6):
    rng = np.random.default_rng(seed)
    t = np.arange(n)
    theta = 2 * np.pi * t / P
    x = np.zeros((channels, n))
    # tooth-to-tooth errors: a once-per-revolution modulation with harmonics 1..20 (sidebands at
    # 27 +- k: every shaft order from 7 to 47 is a line, as on a real gearbox)
    mk = 0.08 / np.arange(1, 21) ** 0.5
    for c in range(channels):
        mod = 1.0 + sum(m * np.cos(k * theta + rng.uniform(0, 2 * np.pi)) for k, m in enumerate(mk, 1))
        for h, a in zip(range(1, 5), (1.0, 0.6, 0.4, 0.3), strict=True):
            x[c] += a * mod * np.cos(h * Z * theta + rng.uniform(0, 2 * np.pi))
        for k, a in LINES.items():
            x[c] += math.sqrt(2) * a * np.cos(k * theta + rng.uniform(0, 2 * np.pi))
        x[c] += 0.6 * np.cos(Z / Z2 * theta + rng.uniform(0, 2 * np.pi))  # the mate's shaft
    path = StructuralPath([1200.0, 3000.0], [0.03, 0.02], [[1.0, 0.0], [0.6, 0.0]],
                          [[1.0, 0.5]] * channels, [20_000.0] * channels, [0.02] * channels)
    x += broadband(path, FS, n, [bb_rms] * channels, rng)
    return x, path


def test_speed_mesh_order_and_mate_of_a_known_recording():
    x, _ = synthetic()
    est = estimate_speed(x)
    assert est.period_samples == pytest.approx(P, rel=1e-4)
    assert est.mesh_order == Z
    assert est.mate_teeth == Z2
    n_rep, kept = repeat_revolutions(x, est.period_samples)
    assert n_rep == 7 and kept[6] > kept[0]  # the 27/63 hunting period: 63 / gcd(27, 63) = 7
    # the rate from a known shaft speed: within 0.01 %
    shaft_hz = FS / P
    assert shaft_hz * est.period_samples == pytest.approx(FS, rel=1e-4)


def test_known_teeth_skip_the_order_search_and_noise_alone_is_refused():
    x, _ = synthetic(n=60_000, seed=1)
    assert estimate_speed(x, mesh_order=Z).period_samples == pytest.approx(P, rel=2e-4)
    with pytest.raises(ValueError, match="no tonal line"):
        estimate_speed(np.random.default_rng(0).standard_normal((2, 40_000)))


def test_envelope_fit_finds_the_paths_modes():
    import scipy.signal

    # each mode driven by its own input: their responses add in power, as the fit's model does
    path = StructuralPath([1200.0, 3000.0], [0.03, 0.02], [[1.0, 0.0], [0.0, 0.6]], [[1.0, 0.5]],
                          [20_000.0], [0.02])
    x = broadband(path, FS, 1 << 19, [1.0], np.random.default_rng(3))
    f, p = scipy.signal.welch(x[0], fs=FS, nperseg=1024)
    fit = fit_envelope(f, p, 2, (200.0, FS / 2.56))
    assert fit["freq_hz"] == pytest.approx([1200.0, 3000.0], rel=0.03)
    assert fit["fit_rms_db"] < 1.0


def test_line_levels_and_the_mesh_share_method():
    x, _ = synthetic(bb_rms=0.0)
    got = line_levels(x, P, list(LINES))
    np.testing.assert_allclose(got, np.repeat(np.array(list(LINES.values()))[:, None], 4, axis=1), rtol=0.02)
    # mesh share of a known mixture: mesh harmonics of power M, a line far from them of power L
    n, fs = 1 << 16, 10_000.0
    t = np.arange(n) / fs
    f_shaft = 20.0
    mesh = sum(math.sqrt(2) * np.cos(2 * np.pi * h * 19 * f_shaft * t) for h in (1, 2))  # power 2
    other = math.sqrt(2) * np.cos(2 * np.pi * 7 * f_shaft * t)  # power 1
    assert mesh_share(mesh + other, fs, f_shaft, 19) == pytest.approx(2 / 3, abs=0.01)
    k = window_indicators(np.random.default_rng(0).standard_normal(1 << 16))["kurtosis"]
    assert abs(k.mean() - 3.0) < 0.05  # Pearson kurtosis: 3 for a Gaussian


def test_level_solve_closed_form():
    # X s_g + Y b = s T and X + Y + L = T: T = 10, L = 1, s = 0.2, s_g = 0.6, b = 0.05
    x, y, ok = solve_levels(10.0, 1.0, 0.2, 0.6, 0.05)
    assert ok and x == pytest.approx((2.0 - 0.45) / 0.55) and x + y == pytest.approx(9.0)
    assert 0.6 * x + 0.05 * y == pytest.approx(2.0)
    # a simulated gear signal less tonal than the recording: no broadband
    x, y, ok = solve_levels(10.0, 1.0, 0.5, 0.3, 0.05)
    assert not ok and y == 0.0 and x == 9.0
    with pytest.raises(ValueError, match="lines carry all"):
        solve_levels(1.0, 2.0, 0.1, 0.5, 0.0)


def _write_csv(path: pathlib.Path, x: np.ndarray) -> None:
    import gzip

    with gzip.open(path, "wt") as fh:
        fh.write(",".join(f"a{i + 1}" for i in range(x.shape[0])) + "\n")
        np.savetxt(fh, x.T, fmt="%.6g", delimiter=",")


def test_calibrate_command_writes_a_config_that_simulate_takes(tmp_path):
    from gearnet.cli import main
    from gearnet.store import SignalStore

    for i in range(2):
        _write_csv(tmp_path / f"h{i}.csv.gz", synthetic(n=60_000, seed=10 + i)[0][:2])
    out = tmp_path / "twin.yaml"
    base = ["data=spectraquest_twin", "data.units_per_class=1", "data.protocol=run", "data.iso_grade=null"]
    args = ["twin", "calibrate", str(tmp_path / "h0.csv.gz"), str(tmp_path / "h1.csv.gz"),
            "--shaft-hz", str(FS / P), "--out", str(out), "--modes", "3", "--reference-runs", "1"]
    for b in base:
        args += ["--base", b]
    assert main(args) == 0
    doc = yaml.safe_load(out.read_text())
    cal = doc["calibration"]
    assert cal["fs_hz"] == pytest.approx(FS, rel=5e-3)  # the rate within 0.5 %
    assert cal["mesh_order"] == Z and cal["mate_teeth"] == Z2
    assert doc["physics"]["gear"] == {"teeth_pinion": Z, "teeth_gear": Z2}
    assert doc["data"]["sensors"]["names"] == ["a1", "a2"]
    assert main(["twin", "calibrate", str(tmp_path / "h0.csv.gz"), "--shaft-hz", "20",
                 "--out", str(out)]) == 2  # exists, no --overwrite
    store = tmp_path / "twin.h5"
    assert main(["simulate", "--config", str(out), "--out", str(store), "--no-progress",
                 "data.segments_per_class=2", "data.run_s=0.33", "data.units_per_class=1",
                 "data.protocol=run"]) == 0
    s = SignalStore(store)
    assert s.channel_names == ["pinion_accel_y_m_per_s2", "a1", "a2"]
    assert s.fs_hz == pytest.approx(cal["fs_hz"]) and s.segment_samples == 2048
    assert s.attrs["units"] == "recording units"


def test_calibrate_refuses_bad_input(tmp_path):
    from gearnet.cli import main

    _write_csv(tmp_path / "h.csv.gz", synthetic(n=30_000)[0][:1])
    base = ["twin", "calibrate", str(tmp_path / "h.csv.gz"), "--out", str(tmp_path / "t.yaml")]
    assert main(base + ["--shaft-hz", "-3"]) == 2
    assert main(base + ["--shaft-hz", "30", "--teeth", "2"]) == 2
    assert main(base + ["--shaft-hz", "30", "--channels", "z9"]) == 2
    with pytest.raises(SystemExit) as exc:  # argparse: one of the two
        main(base + ["--shaft-hz", "30", "--fs-hz", "1000"])
    assert exc.value.code == 2
    assert not (tmp_path / "t.yaml").exists()


@pytest.mark.skipif(not SQ.is_dir(), reason="the SpectraQuest recording is not here")
def test_real_recording_rate_and_tooth_order_within_half_a_percent():
    from gearnet.io.readers import read_recording

    for name, period in (("h30hz0.csv.gz", 430.2), ("h30hz10.csv.gz", 430.2), ("h30hz90.csv.gz", 432.3)):
        x = np.asarray(read_recording(SQ / name).signals, float).T
        est = estimate_speed(x)
        assert est.mesh_order == 32
        assert 30.0 * est.period_samples == pytest.approx(30.0 * period, rel=5e-3)


def test_a_calibration_whose_twin_holds_no_mesh_tone_fails_and_a_missed_channel_warns(tmp_path, capsys):
    """Issue 34 item 7: `--shaft-hz 3000` (a rate of 1.55 MHz: the twin's mesh at 81 kHz, where its
    path carries nothing) exited 0 with the success line and `mesh_share_target: none` on every
    channel; a twin that misses one channel's mesh share said nothing."""
    from gearnet.cli import main
    from gearnet.physics.twin.calibration import MESH_MISS_FACTOR, check_mesh_share

    _write_csv(tmp_path / "h.csv.gz", synthetic(n=30_000, seed=3)[0][:2])
    out = tmp_path / "t.yaml"
    args = ["twin", "calibrate", str(tmp_path / "h.csv.gz"), "--out", str(out), "--modes", "2",
            "--reference-runs", "1"]
    assert main(args + ["--shaft-hz", "3000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("gearnet twin: error: twin calibrate: no mesh tone matched on any channel ['a1', 'a2'] "
                              "(shaft 3000 Hz x 27 teeth = mesh 8.1e+04 Hz, mate 63 teeth")
    assert "[twin] rate" not in "\n".join(err) and not out.exists()
    assert main(args + ["--shaft-hz", str(FS / P)]) == 0  # the right speed: matched, no warning
    assert "warning" not in capsys.readouterr().err
    # one channel missed by more than the factor: one line naming it; the other matched
    notes = check_mesh_share(["a1", "a2"], [0.2, 0.2], [0.2, 0.2 / (MESH_MISS_FACTOR * 1.5)], f_shaft=30.0,
                             teeth=32, mate_teeth=80, fs_hz=12800.0)
    assert len(notes) == 1 and notes[0].startswith("twin calibrate: warning: channel 'a2': the twin's mesh share "
                                                   "6.67 % misses the recorded 20 % by more than a factor 2")
    with pytest.raises(ValueError, match=r"no mesh tone matched on any channel \['a1'\] \(shaft 30 Hz x 32 teeth = "
                                         r"mesh 960 Hz, mate 80 teeth, rate 1.28e\+04 Hz\): mesh share recorded vs "
                                         r"twin a1 0 % vs 1.5 %"):
        check_mesh_share(["a1"], [0.0], [0.015], f_shaft=30.0, teeth=32, mate_teeth=80, fs_hz=12800.0)
