"""Issue 34 item 11: messages that name the file and say what was expected, where numpy's own
words (`zero-size array to reduction operation maximum`), a "no tonal line" for one NaN sample,
a leaked RuntimeWarning for a constant channel, or a success on a pure tone came out before."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from gearnet.cli import main

FS = 12906.0


def _csv(path, x):
    np.savetxt(path, x, delimiter=",", header=",".join(f"a{i + 1}" for i in range(x.shape[1])), comments="")
    return path


def _gearbox(n: int, seed: int = 0) -> np.ndarray:
    """A 32-tooth mesh at 30 Hz with its harmonics, shaft lines and noise, on two channels."""
    t = np.arange(n) / FS
    rng = np.random.default_rng(seed)
    x = sum(a * np.sin(2 * np.pi * h * 32 * 30.0 * t) for h, a in ((1, 1.0), (2, 0.4), (3, 0.2)))
    x = x + 0.2 * np.sin(2 * np.pi * 30.0 * t) * (1 + np.sin(2 * np.pi * 32 * 30.0 * t))
    return np.stack([x + 0.05 * rng.standard_normal(n), x + 0.05 * rng.standard_normal(n)], axis=1)


@pytest.mark.parametrize("case, expected", [
    ("short", "short.csv: 200 samples; a calibration needs at least 8192"),
    ("nan", "nan.csv: non-finite values (NaN/inf) in channel 'a1' at samples 1000..1000 (1 samples)"),
    ("constant", "constant.csv: channel(s) ['a2'] constant: no vibration to calibrate from"),
    ("tone", "tone.csv: no shaft line beside the mesh line"),
    ("noise", "noise.csv: no tonal line in the recording: its speed cannot be estimated"),
])
def test_twin_calibrate_names_the_file_and_what_it_cannot_read(tmp_path, capsys, case, expected):
    n = 60_000
    x = {"short": lambda: _gearbox(200),
         "nan": lambda: _gearbox(n),
         "constant": lambda: np.stack([_gearbox(n)[:, 0], np.ones(n)], axis=1),
         "tone": lambda: np.stack([np.sin(2 * np.pi * 960.0 * np.arange(n) / FS)] * 2, axis=1),
         "noise": lambda: np.random.default_rng(1).standard_normal((n, 2))}[case]()
    if case == "nan":
        x[1000, 0] = np.nan
    f = _csv(tmp_path / f"{case}.csv", x)
    out = tmp_path / "twin.yaml"
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no numpy warning leaks
        assert main(["twin", "calibrate", str(f), "--shaft-hz", "30", "--out", str(out)]) == 2
    lines = [ln for ln in capsys.readouterr().err.splitlines() if not ln.startswith("[twin] read")]
    assert len(lines) == 1 and lines[0].startswith("gearnet twin: error: ") and expected in lines[0], lines
    assert not out.exists()


def test_the_same_gearbox_with_shaft_lines_calibrates(tmp_path):
    """The reference for the cases above: the refusals are the inputs', not the calibration's."""
    f = _csv(tmp_path / "ok.csv", _gearbox(60_000))
    assert main(["twin", "calibrate", str(f), "--shaft-hz", "30", "--teeth", "32", "--mate-teeth", "80", "--out",
                 str(tmp_path / "twin.yaml")]) == 0
    import yaml

    doc = yaml.safe_load((tmp_path / "twin.yaml").read_text())
    assert doc["data"]["fs_hz"] == pytest.approx(FS, rel=1e-3)  # 30 Hz x the samples of one revolution


def test_predict_refuses_a_rate_or_speed_that_is_no_number(tmp_path, capsys):
    from test_predict import write_checkpoint

    ckpt = write_checkpoint(tmp_path / "c.ckpt", fs_hz=1000.0, fs_hz_known=True)
    f = _csv(tmp_path / "r.csv", np.random.default_rng(0).standard_normal((2048, 4)))
    for flag in ("--fs-hz", "--shaft-hz"):
        for value in ("nan", "inf", "-5"):
            assert main(["predict", "--checkpoint", str(ckpt), flag, value, str(f)]) == 2
            assert f"{flag} = {float(value):g}: expected a finite number > 0 (Hz)" in capsys.readouterr().err


def test_a_speed_estimate_error_names_the_recording(tmp_path):
    from gearnet.features.feature_sets import segment_shaft_hz
    from gearnet.store import SignalStore, SignalStoreWriter

    path = tmp_path / "s.h5"
    with SignalStoreWriter(path, fs_hz=1000.0, class_names=["healthy", "broken"], channel_names=["a1"],
                           segment_samples=256) as w:
        w.append(np.random.default_rng(0).standard_normal((2, 1, 256)), label=0, fault="healthy", run_id=0,
                 source="bench_07.csv")
    # 19 teeth x 30 Hz = 570 Hz: above the 500 Hz Nyquist frequency of this store
    with pytest.raises(ValueError, match=r"features.speed_estimate: recording 'bench_07.csv' of .*s\.h5: the mesh "
                                         r"frequency 19 x 30 Hz is above Nyquist"):
        segment_shaft_hz(SignalStore(path), estimate={"enabled": True, "min_hz": 30.0, "max_hz": 40.0})


def test_an_existing_file_as_output_is_named_with_its_flag(tmp_path, capsys):
    """`gearnet report --out FILE` said `[Errno 17] File exists: 'e.csv'`; `gearnet import` called
    its flag `out`."""
    f = tmp_path / "e.csv"
    f.write_text("kept\n")
    assert main(["report", "--out", str(f), str(tmp_path)]) == 2
    assert f"--out {f} is a file: expected a folder for report.csv and report.png" in capsys.readouterr().err
    assert f.read_text() == "kept\n"
    rec = _csv(tmp_path / "r.csv", _gearbox(4096))
    store = tmp_path / "s.h5"
    store.write_bytes(b"old")
    assert main(["import", str(rec), "--label", "healthy", "--fs-hz", str(FS), "--segment-samples", "1024",
                 "--out", str(store)]) == 2
    assert f"--out {store} already exists; pass --overwrite to replace it" in capsys.readouterr().err
    assert store.read_bytes() == b"old"


def test_values_in_messages_read_as_written_not_as_numpy_reprs():
    """`np.float64(nan)` appeared in messages where a numpy value reached a check."""
    from gearnet.physics.checks import check_number
    from gearnet.utils.inputs import shown

    assert shown(np.float64("nan")) == "nan" and shown(np.int32(7)) == "7" and shown(np.array([1.0])) == "[1.0]"
    assert shown(float("inf")) == "inf" and shown("x") == "'x'" and shown(None) == "None"
    with pytest.raises(ValueError, match=r"^data\.load_nm = nan: expected a finite number > 0$"):
        check_number("data", "load_nm", np.float64("nan"), lo=0.0, lo_open=True)
