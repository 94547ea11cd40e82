"""gearnet.deploy.recording: one recording through a pipeline as a library call (no command, no
output file), on a stub pipeline whose answers are worked out by hand."""

from __future__ import annotations

import hashlib
import logging

import numpy as np
import pytest

from gearnet.deploy.pipeline import WindowPredictions
from gearnet.deploy.recording import (
    RecordingPrediction,
    TachoOptions,
    in_training_data,
    match_channels,
    predict_recording,
)
from gearnet.utils.pulses import MAX_PULSE_JUMP

S = 100  # samples per window
FS_HZ = 1000.0


class StubPipeline:
    """A two-class pipeline: "broken" where a window's channel ``a`` has a positive mean, else
    "healthy"; its one model input is that mean (so |mean| > the guard's limit is out of range)."""

    channels = ["a", "b"]
    store_channels = None
    channel_indices = None
    class_names = ["healthy", "broken"]
    fs_hz = FS_HZ
    fs_hz_known = True
    segment_samples = S
    tacho_pulses_per_rev = 10
    feature_names = ["mean_a"]
    n_features = 1
    feature_stats = {"min": [-1.0], "max": [1.0], "std": [0.5]}  # in range: [-2.5, 2.5]

    def __init__(self):
        self.seen = None

    def predict_windows(self, x, batch_size=256, timer=None, *, pulses=None, pulses_per_rev=1):
        self.seen = (np.asarray(x), pulses, pulses_per_rev)
        mean_a = np.asarray(x)[:, 0, :].mean(axis=1)
        p = (mean_a > 0).astype(float)
        flat = np.ptp(np.asarray(x), axis=-1) == 0
        return WindowPredictions(np.stack([1 - p, p], axis=1), mean_a[:, None], flat)


def write_csv(path, a, b, header="a,b"):
    with open(path, "w") as fh:
        fh.write(header + "\n")
        np.savetxt(fh, np.stack([a, b], axis=1), delimiter=",", fmt="%.6g")
    return path


def five_windows():
    """Channel a: windows 0-2 at mean +1 (broken), 3-4 at mean -1 (healthy); b varies."""
    rng = np.random.default_rng(0)
    means = np.repeat([1.0, 1.0, 1.0, -1.0, -1.0], S)
    return means + 0.1 * rng.standard_normal(5 * S), rng.standard_normal(5 * S)


def test_records_and_summary_by_hand(tmp_path):
    a, b = five_windows()
    path = write_csv(tmp_path / "rec.csv", a, b)
    pipe = StubPipeline()
    out = predict_recording(pipe, path, fs_hz=FS_HZ)
    assert isinstance(out, RecordingPrediction)
    assert [r["prediction"] for r in out.records] == ["broken"] * 3 + ["healthy"] * 2
    assert [r["start_sample"] for r in out.records] == [0, 100, 200, 300, 400]
    assert out.records[0]["probabilities"] == {"healthy": 0.0, "broken": 1.0}
    assert out.summary == {"file": str(path), "summary": {
        "windows": 5, "majority": "broken", "share": 3 / 5, "counts": {"healthy": 2, "broken": 3},
        "out_of_range": 0, "sensor_fault": 0}}
    # the windows handed to the model are the file's samples, channel a first
    np.testing.assert_allclose(pipe.seen[0][1, 0], a[S:2 * S], rtol=1e-5)
    np.testing.assert_allclose(pipe.seen[0][1, 1], b[S:2 * S], rtol=1e-5)


def test_channels_matched_by_name_whatever_the_column_order(tmp_path):
    a, b = five_windows()
    path = write_csv(tmp_path / "swapped.csv", b, a, header="b,a")
    pipe = StubPipeline()
    predict_recording(pipe, path, fs_hz=FS_HZ)
    np.testing.assert_allclose(pipe.seen[0][0, 0], a[:S], rtol=1e-5)
    x = np.zeros((4, 3))
    with pytest.raises(ValueError, match=r"rec\.csv: 3 columns \['x', 'y', 'z'\]; the checkpoint expects 2 channels"):
        match_channels(x, ["x", "y", "z"], pipe, "rec.csv")
    assert match_channels(x[:, :2], ["0", "1"], pipe, "rec.csv").shape == (4, 2)  # by position


def test_rate_and_length_errors_name_the_file(tmp_path):
    a, b = five_windows()
    path = write_csv(tmp_path / "rec.csv", a, b)
    with pytest.raises(ValueError, match=r"rec\.csv: the file stores no sampling rate; give it with --fs-hz"):
        predict_recording(StubPipeline(), path)
    with pytest.raises(ValueError,
                       match=r"rec\.csv: sampling rate 2000 Hz does not fit the checkpoint, trained at 1000"):
        predict_recording(StubPipeline(), path, fs_hz=2000.0)
    short = write_csv(tmp_path / "short.csv", a[:50], b[:50])
    with pytest.raises(ValueError, match=r"short\.csv: 50 samples, shorter than one window"):
        predict_recording(StubPipeline(), short, fs_hz=FS_HZ)


def test_out_of_range_windows_are_flagged_logged_or_refused(tmp_path, caplog):
    a, b = five_windows()
    a[4 * S:] += 4.0  # window 4: mean 3 > 2.5, the training range + 3 std (not flat)
    path = write_csv(tmp_path / "rec.csv", a, b)
    with caplog.at_level(logging.WARNING, logger="gearnet"):
        out = predict_recording(StubPipeline(), path, fs_hz=FS_HZ)
    assert [r["out_of_range"] for r in out.records] == [False] * 4 + [True]
    assert out.summary["summary"]["out_of_range"] == 1
    assert any("rec.csv" in r.getMessage() for r in caplog.records)  # the default: the logger
    heard = []
    predict_recording(StubPipeline(), path, fs_hz=FS_HZ, warn=heard.append)
    assert len(heard) == 1 and "rec.csv" in heard[0]
    with pytest.raises(ValueError, match="--strict refuses such windows"):
        predict_recording(StubPipeline(), path, fs_hz=FS_HZ, strict=True)


def test_tachometer_column_is_taken_out_and_its_pulses_cut_per_window(tmp_path):
    a, b = five_windows()
    t = np.arange(5 * S) / FS_HZ
    tacho = (np.mod(t, 0.02) < 0.002).astype(float)  # a pulse every 20 ms: 50 Hz
    with open(tmp_path / "tacho.csv", "w") as fh:
        fh.write("a,tacho,b\n")
        np.savetxt(fh, np.stack([a, tacho, b], axis=1), delimiter=",", fmt="%.6g")
    pipe = StubPipeline()
    predict_recording(pipe, tmp_path / "tacho.csv", fs_hz=FS_HZ,
                      tacho=TachoOptions.for_pipeline("tacho", pipe))
    x, pulses, ppr = pipe.seen
    assert x.shape == (5, 2, S) and ppr == 10  # the checkpoint's pulses per revolution
    assert len(pulses) == 5
    intervals = np.diff(pulses[2])
    np.testing.assert_allclose(intervals, 0.02, atol=1.5 / FS_HZ)  # every 20 ms, to a sample


def test_tacho_options_are_checked_once():
    assert TachoOptions("t").max_jump == MAX_PULSE_JUMP and TachoOptions("t").pulses_per_rev == 1
    assert TachoOptions.for_pipeline(2, StubPipeline(), pulses_per_rev=3).pulses_per_rev == 3
    with pytest.raises(ValueError, match="--pulses-per-rev must be an integer >= 1, got 1.5"):
        TachoOptions("t", pulses_per_rev=1.5)
    with pytest.raises(ValueError, match="--max-pulse-jump must be a number > 1, got 0.5"):
        TachoOptions("t", max_jump=0.5)
    with pytest.raises(ValueError, match="--tacho-threshold must be a finite number .*, got nan"):
        TachoOptions("t", threshold=float("nan"))


def test_in_training_data_by_sha256(tmp_path):
    path = tmp_path / "rec.bin"
    path.write_bytes(b"some bytes")
    digest = hashlib.sha256(b"some bytes").hexdigest()
    assert in_training_data(path, [digest])
    assert not in_training_data(path, ["0" * 64])
    assert not in_training_data(tmp_path / "missing.bin", [digest])
    assert not in_training_data(path, [])
