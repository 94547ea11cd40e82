"""Issue 34 (hardening round 4): outputs that are inputs, ``--config`` files that bypassed the key
checks, a YAML alias bomb, a settings file that is no mapping.

Each test names the item of issue 34 it covers; each failed on the code before the fix.
"""

from __future__ import annotations

import numpy as np
import pytest

from gearnet.cli import main
from gearnet.config import MAX_SETTINGS_ELEMENTS, compose_with_file, load_settings_file

BASE_FILE = "base: [data=simulated]\ndata:\n  segments_per_class: 12\n  segment_s: 0.05\n"


def test_twin_calibrate_refuses_to_write_over_a_recording(tmp_path, capsys):
    """Item 1: `twin calibrate victim.csv --out victim.csv --overwrite` turned the recording into YAML."""
    victim = tmp_path / "victim.csv"
    x = np.random.default_rng(0).standard_normal((4000, 2))
    victim.write_text("a1,a2\n" + "\n".join(f"{a:.6f},{b:.6f}" for a, b in x) + "\n")
    before = victim.read_bytes()
    assert main(["twin", "calibrate", str(victim), "--shaft-hz", "30", "--out", str(victim), "--overwrite"]) == 2
    assert "is also an input" in capsys.readouterr().err
    assert victim.read_bytes() == before


def test_simulate_refuses_to_write_over_its_settings_file(tmp_path, capsys):
    """Item 1: `simulate --config t.yaml --out t.yaml --overwrite` turned the settings file into a store."""
    settings = tmp_path / "t.yaml"
    settings.write_text(BASE_FILE)
    before = settings.read_bytes()
    assert main(["simulate", "--config", str(settings), "--out", str(settings), "--overwrite",
                 "--no-progress"]) == 2
    assert "is also an input" in capsys.readouterr().err
    assert settings.read_bytes() == before


def test_config_files_get_the_key_checks_of_the_command_line(tmp_path):
    """Item 4: unknown keys in a --config file or in the overrides after it were accepted and
    ignored, and `~data.classes.broken` was ignored."""
    settings = tmp_path / "t.yaml"
    settings.write_text(BASE_FILE)
    with pytest.raises(ValueError, match=r"no key 'data\.fs_hzz' \(did you mean 'fs_hz'\?\)"):
        compose_with_file(settings, ["data.fs_hzz=25600"])
    with pytest.raises(ValueError, match=r"no key 'data\.segment_S' \(did you mean 'segment_s'\?\)"):
        compose_with_file(settings, ["data.segment_S=0.05"])
    typo = tmp_path / "typo.yaml"
    typo.write_text("base: [data=simulated]\ndata:\n  segments_per_clas: 12\n")
    with pytest.raises(ValueError, match=r"typo\.yaml: data\.segments_per_clas: no such key "
                                         r"\(did you mean 'segments_per_class'\?\)"):
        compose_with_file(typo)
    cfg = compose_with_file(settings, ["~data.classes.broken", "data.fs_hz=12800", "+data.note=x"])
    assert "broken" not in cfg.data.classes and "healthy" in cfg.data.classes
    assert cfg.data.fs_hz == 12800 and cfg.data.note == "x" and cfg.data.segments_per_class == 12
    with pytest.raises(ValueError, match=r"no key 'data\.classes\.brokn' to delete \(did you mean 'broken'\?\)"):
        compose_with_file(settings, ["~data.classes.brokn"])


def test_an_alias_bomb_is_refused_from_its_node_graph(tmp_path):
    """Item 5: a 577-byte file of nested aliases hung for minutes while it expanded."""
    levels = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    levels += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 9)]
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("\n".join(levels) + "\ndata: {classes: *a8}\n")  # 10^9 elements expanded
    assert bomb.stat().st_size < 800
    with pytest.raises(ValueError, match=rf"bomb\.yaml: expands to more than {MAX_SETTINGS_ELEMENTS} YAML elements"):
        load_settings_file(bomb)
    loop = tmp_path / "loop.yaml"
    loop.write_text("data: &d {again: *d}\n")
    with pytest.raises(ValueError, match=r"loop\.yaml: (expands to more than|not a YAML settings file)"):
        load_settings_file(loop)
    # a file of a few shared anchors is fine: each alias counts where it expands
    ok = tmp_path / "ok.yaml"
    ok.write_text("common: &c {speed_rpm: 1200.0}\ndata: *c\n")
    assert load_settings_file(ok)["data"] == {"speed_rpm": 1200.0}


def test_a_settings_file_whose_group_is_no_mapping_is_one_line(tmp_path, capsys):
    """Item 8: `data: 5` in a --config file raised an AttributeError traceback."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("data: 5\n")
    assert main(["simulate", "--config", str(bad), "--out", str(tmp_path / "x.h5"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml: data = 5: expected a mapping of settings" in err and "Traceback" not in err
    base = tmp_path / "base.yaml"
    base.write_text("base: data=simulated\ndata: {}\n")
    with pytest.raises(ValueError, match=r"base = 'data=simulated': expected a list of group=option entries"):
        compose_with_file(base)


def test_twin_calibrate_takes_the_rate_a_file_stores(tmp_path, capsys):
    """Item 3: `twin calibrate` ignored the rate stored in a WAV file (a 25 kHz file came out at the
    rate implied by --shaft-hz), and a conflicting --fs-hz silently won."""
    import scipy.io.wavfile
    import yaml
    from test_twin import FS, P, Z, synthetic

    wav = tmp_path / "h.wav"
    scipy.io.wavfile.write(wav, int(FS), synthetic(n=60_000, seed=3)[0][:2].T.astype(np.float32))
    out = tmp_path / "twin.yaml"
    args = ["twin", "calibrate", str(wav), "--out", str(out), "--modes", "3", "--reference-runs", "1",
            "--base", "data=spectraquest_twin", "--base", "data.units_per_class=1", "--base", "data.protocol=run",
            "--base", "data.iso_grade=null"]
    assert main(args + ["--fs-hz", "12906"]) == 2
    assert "h.wav: the file's sampling rate is 25000 Hz but --fs-hz 12906 was given" in capsys.readouterr().err
    assert not out.exists()
    assert main(args + ["--shaft-hz", "20"]) == 0  # 20 Hz would imply 20 x 517.3 = 10 346 Hz
    assert "the recordings store their rate (25000 Hz)" in capsys.readouterr().err
    cal = yaml.safe_load(out.read_text())["calibration"]
    assert cal["fs_hz"] == FS and cal["mesh_order"] == Z
    assert FS / min(r["period_samples"] for r in cal["recordings"]) == pytest.approx(FS / P, rel=1e-3)


def test_rates_and_sizes_are_bounded_before_anything_is_allocated(tmp_path, capsys):
    """Item 8: `--shaft-hz 1e9` (a MemoryError after minutes, 359 GiB), `--shaft-hz inf`
    (ZeroDivisionError) and `data.sensors.ranges.n_modes=100000` (86 s, then MemoryError)."""
    from test_twin import _write_csv, synthetic

    from gearnet.physics.sensing.acquisition import MAX_PATH_MODES, PathRanges

    rec = tmp_path / "h.csv.gz"
    _write_csv(rec, synthetic(n=30_000, seed=4)[0][:1])
    base = ["twin", "calibrate", str(rec), "--out", str(tmp_path / "t.yaml")]
    assert main(base + ["--shaft-hz", "1e9"]) == 2
    err = capsys.readouterr().err
    assert "a sampling rate of 5.174e+11 Hz (--shaft-hz 1e+09 Hz x the shortest shaft period, 517.4 samples)" in err
    assert "expected 100 to 2e+06 Hz" in err
    for bad in ("inf", "nan", "0.001"):
        assert main(base + ["--shaft-hz", bad]) == 2
        assert ("expected a finite number > 0" in capsys.readouterr().err) or bad == "0.001"
    assert not (tmp_path / "t.yaml").exists()
    with pytest.raises(ValueError, match=rf"data\.sensors\.ranges\.n_modes = 100000: expected an integer in "
                                         rf"1\.\.{MAX_PATH_MODES}"):
        PathRanges(n_modes=100000)


def test_a_vibration_channel_named_as_the_tachometer_is_refused(tmp_path):
    """Item 2: `--tacho-column` on a column that holds vibration gave pulses at the vibration's
    dominant frequency (380 Hz against a 20 Hz shaft), 20/20 windows "faulty" and exit 0."""
    from gearnet.io.importer import import_recordings
    from gearnet.io.tacho import MIN_LEVEL_SHARE, level_share

    fs, n = 5000.0, 20_000
    t = np.arange(n) / fs
    rng = np.random.default_rng(5)
    vib = np.sin(2 * np.pi * 380 * t) * (1 + 0.5 * rng.standard_normal(n)) + rng.standard_normal(n)
    tacho = (np.mod(20 * t, 1.0) < 0.1).astype(float) * 5.0  # 20 Hz, once per revolution
    assert level_share(vib) < MIN_LEVEL_SHARE < level_share(tacho)
    rec = tmp_path / "rec.csv"
    rec.write_text("a1,vib,tacho\n" + "\n".join(f"{a:.5f},{v:.5f},{p:.1f}"
                                                for a, v, p in zip(rng.standard_normal(n), vib, tacho, strict=True)))
    common = dict(segment_samples=1000, fs_hz=fs, channels=["a1"], label="healthy")
    with pytest.raises(ValueError, match=r"rec\.csv: the tachometer channel is no pulse train: \d+ % of its "
                                         r"samples lie near its two levels"):
        import_recordings([rec], tmp_path / "bad.h5", tacho_column="vib", **common)
    assert not (tmp_path / "bad.h5").exists()
    path = import_recordings([rec], tmp_path / "ok.h5", tacho_column="tacho", **common)
    assert path.exists()


def test_a_rate_whose_band_holds_no_mesh_is_refused():
    """Item 7: a twin whose mesh frequency lies above its recorded band (`fs_hz: 2000` with a 32T
    gear at 30 Hz: the mesh at 960 Hz, the band 781 Hz) was simulated as if nothing were wrong."""
    from gearnet.config import compose, simulation_settings
    from gearnet.physics.dataset.settings import GeneratorConfig

    def config(*overrides):
        return GeneratorConfig.from_config(*simulation_settings(compose(["data=spectraquest_twin", *overrides])))

    with pytest.raises(ValueError, match=r"data\.fs_hz = 2000 Hz records up to 781\.25 Hz \(fs / 2\.56\), below the "
                                         r"gear mesh at [\d.]+ Hz \(32 teeth x"):
        config("data.fs_hz=2000")
    assert config().fs_hz > 2.56 * 32 * 30


def test_messages_name_what_was_given(tmp_path, capsys):
    """Item 11: "bad override(s) []" when no override was given, and "--out ... exists
    (overwrite=True)" for the default data.path when no --out was given."""
    existing = tmp_path / "store.h5"
    existing.write_bytes(b"not mine to replace")
    assert main(["simulate", f"data.path={existing}", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"data.path {existing} already exists; pass --overwrite to replace it" in err
    assert "overwrite=True" not in err and existing.read_bytes() == b"not mine to replace"
    assert main(["simulate", "data=nope", "--no-progress"]) == 2
    assert "bad override(s) ['data=nope']" in capsys.readouterr().err
