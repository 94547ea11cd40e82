"""A recorded tachometer channel: `gearnet import --tacho-column` stores its pulses beside the
signals, the errors name file and window, training records the tachometer as its speed source,
and `gearnet predict --tacho-column` uses the pulses."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from test_train import _cfg

from gearnet.cli import main
from gearnet.io.importer import import_recordings
from gearnet.store import SignalStore

FS = 6400.0
N = 24000  # 3.75 s


def _recording(path, broken: bool, seed: int, *, drop_pulse: int | None = None, speed=None):
    """CSV with a vibration channel and a tachometer (a trapezoidal pulse once per revolution whose
    rising edge crosses 0.5 when the angle passes 2 pi k); the shaft speeds up by 4 % over the
    recording, so the angle is not linear in time.  Returns the true pulse times (s)."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) / FS
    f0 = 20.0 if speed is None else speed
    phi = 2 * np.pi * (f0 * t + 0.5 * (0.04 * f0 / t[-1]) * t**2 + 0.2)  # angle, rad
    x = np.sin(19 * phi) + 0.2 * rng.normal(size=N)
    if broken:
        x += 2.0 * np.exp(-((np.mod(phi, 2 * np.pi) - 1.0) / 0.04) ** 2)
    ks = np.arange(np.ceil(phi[0] / (2 * np.pi)), np.floor(phi[-1] / (2 * np.pi)) + 1)
    a = 0.5 * (0.04 * f0 / t[-1])  # phi / 2 pi = f0 t + a t^2 + 0.2: solve for each mark k
    true = (-f0 + np.sqrt(f0**2 + 4 * a * (ks - 0.2))) / (2 * a)
    tacho = 0.5 + 0.5 * np.clip(4.0 * np.sin(phi), -1.0, 1.0)
    if drop_pulse is not None:  # the mark of revolution k is not seen: that revolution stays low
        tacho[np.floor(phi / (2 * np.pi)) == ks[drop_pulse]] = 0.0
    np.savetxt(path, np.stack([x, tacho], axis=1), delimiter=",", header="a1,tacho", comments="")
    return np.asarray(true)


@pytest.fixture(scope="module")
def tacho_store(tmp_path_factory):
    root = tmp_path_factory.mktemp("tacho")
    truth = {}
    for i in range(4):
        for label in ("healthy", "broken"):
            p = root / f"{label}_{i}.csv"
            truth[p.name] = _recording(p, label == "broken", seed=i + (10 if label == "broken" else 0))
    manifest = root / "labels.csv"
    manifest.write_text("file,label\n" + "".join(f"{n},{n.split('_')[0]}\n" for n in sorted(truth)))
    out = root / "t.h5"
    assert main(["import", "--manifest", str(manifest), "--out", str(out), "--fs-hz", str(FS),
                 "--segment-samples", "3200", "--tacho-column", "tacho"]) == 0
    return out, truth, root, manifest


def test_import_stores_the_pulses_beside_the_signals(tacho_store):
    out, truth, _, _ = tacho_store
    s = SignalStore(out)
    assert s.channel_names == ["a1"]  # the pulse channel is not a vibration channel
    assert s.attrs["tacho_pulses_per_rev"] == 1 and s.attrs["tacho_column"] == "tacho"
    starts, sources = s.meta("start_sample"), s.meta("source")
    for i in range(s.n_segments):
        t0 = starts[i] / FS
        true = truth[sources[i]] - t0
        got = s.ragged("tacho_s", [i])[0]
        inside = true[(true >= 0) & (true < 3200 / FS)]
        # the edge is linear about its crossing: interpolation between two samples recovers it
        np.testing.assert_allclose(got[(got >= 0) & (got < 3200 / FS)], inside, atol=1e-7)
        assert got[0] < 0 or starts[i] == 0  # the nearest pulse before the window, where one exists
    assert s.verify()  # the ragged column is covered by the content hash


def test_bad_pulse_channels_are_refused_naming_file_and_window(tmp_path, capsys):
    lost = tmp_path / "lost.csv"
    _recording(lost, False, 0, drop_pulse=30)
    assert main(["import", str(lost), "--out", str(tmp_path / "a.h5"), "--fs-hz", str(FS), "--label", "healthy",
                 "--segment-samples", "3200", "--tacho-column", "tacho"]) == 2
    err = capsys.readouterr().err
    assert "lost.csv: window" in err and "lost or spurious pulse" in err and "ratio" in err
    slow = tmp_path / "slow.csv"
    _recording(slow, False, 0, speed=0.5)  # one revolution per 2 s: a 0.05 s window sees < 2 pulses
    assert main(["import", str(slow), "--out", str(tmp_path / "b.h5"), "--fs-hz", str(FS), "--label", "healthy",
                 "--segment-samples", "320", "--tacho-column", "tacho"]) == 2
    err = capsys.readouterr().err
    assert "slow.csv: window 0 (samples 0..319)" in err and "at least 2" in err
    assert main(["import", str(slow), "--out", str(tmp_path / "c.h5"), "--fs-hz", str(FS), "--label", "healthy",
                 "--segment-samples", "320", "--tacho-column", "nope"]) == 2
    assert "no tachometer column 'nope'" in capsys.readouterr().err
    assert not any(tmp_path.glob("*.h5"))
    with pytest.raises(ValueError, match="pulses_per_rev"):
        import_recordings([slow], tmp_path / "d.h5", fs_hz=FS, label="healthy", segment_samples=320,
                          tacho_column="tacho", pulses_per_rev=0)


def test_training_uses_the_tachometer_and_predict_uses_the_pulse_column(tmp_path, tacho_store):
    from gearnet.deploy.pipeline import GearnetPipeline
    from gearnet.training.experiment import run

    out, _, root, manifest = tacho_store
    # the plain top 3: on these two tight classes every gear metric that separates them has a pooled
    # |r| > 0.95 with the best, so features.redundancy=correlation would leave one (docs/features.md)
    cfg = _cfg(tmp_path, ["task=detection", "model=knn", "data=store", f"data.path={out}", "features=gear",
                          "features.gear.samples_per_rev=512", "features.redundancy=none"])
    metrics = run(cfg, tmp_path)
    assert metrics["speed_source"] == "tachometer" and metrics["feature_set"] == "gear"
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["speed_source"] == "tachometer"
    ckpt = tmp_path / "checkpoints" / "best.ckpt"
    assert GearnetPipeline.from_checkpoint(ckpt).speed_source == "tachometer"
    pred = tmp_path / "pred.jsonl"
    rec = root / "broken_3.csv"
    assert main(["predict", "--checkpoint", str(ckpt), "--fs-hz", str(FS), "--tacho-column", "tacho",
                 "--labels", str(manifest), "--out", str(pred), str(rec), str(root / "healthy_3.csv")]) == 0
    lines = [json.loads(s) for s in pred.read_text().splitlines()]
    assert lines[-1]["score"]["windows"] == 14
    assert lines[-1]["score"]["accuracy"] >= 0.9  # the fault sits at one shaft angle: the TSA finds it
    # with the tachometer features, from_checkpoint's windows match the store's by position
    cfg2 = _cfg(tmp_path / "nt", ["task=detection", "model=knn", "data=store", f"data.path={out}", "features=gear",
                                  "features.gear.samples_per_rev=512", "features.tacho=false", "data.shaft_hz=20.4",
                                  "features.redundancy=none"])
    assert run(cfg2, tmp_path / "nt")["speed_source"] == "given"


def test_a_tachometer_read_with_the_wrong_pulse_count_is_reported(tmp_path, tacho_store, capsys):
    """Issue 34 item 2: with 2 pulses per revolution where 1 is assumed (or the reverse), predict
    gave every window a class at twice (half) the speed, out_of_range 0, and no word of it.  The
    import now records each window's pulse speed, so the checkpoint knows its training speeds; the
    mesh line of the 19-tooth gear says which count fits."""
    import torch

    from gearnet.training.experiment import run

    out, _, root, _ = tacho_store
    assert np.allclose(SignalStore(out).meta("speed_rpm") / 60.0, 20.4, rtol=0.03)  # 20-20.8 Hz sweep
    cfg = _cfg(tmp_path, ["task=detection", "model=knn", "data=store", f"data.path={out}", "features=gear",
                          "features.gear.samples_per_rev=512", "features.redundancy=none"])
    run(cfg, tmp_path)
    ckpt = tmp_path / "checkpoints" / "best.ckpt"
    trained = torch.load(ckpt, map_location="cpu", weights_only=False)["gearnet"]["training_speeds_hz"]
    assert min(trained) > 19.5 and max(trained) < 21.2
    rec = root / "healthy_3.csv"
    pred = tmp_path / "p.jsonl"
    args = ["predict", "--checkpoint", str(ckpt), "--fs-hz", str(FS), "--tacho-column", "tacho", "--out", str(pred),
            "--overwrite"]
    capsys.readouterr()
    assert main([*args, "--pulses-per-rev", "1", str(rec)]) == 0
    summary = json.loads(pred.read_text().splitlines()[-1])["summary"]
    assert summary["windows"] == 7 and summary["speed_unseen"] == 0
    err = capsys.readouterr().err
    assert "mesh line" not in err and "never saw this speed" not in err
    # 2 pulses per revolution assumed: the pulses give ~10.2 Hz; the mesh line 19 x 20.4 Hz is where
    # 1 pulse per revolution puts it.  The TSA grid (512 angle samples) cannot hold a 10 Hz
    # revolution (627 samples): refused in words for predict, naming the file and the pulse count
    assert main([*args, "--pulses-per-rev", "2", str(rec)]) == 2
    err = capsys.readouterr().err
    assert re.search(r"healthy_3.csv: the tachometer.s pulses give 10\.\d+ Hz at --pulses-per-rev 2", err), err
    assert "is it --pulses-per-rev 1?" in err
    assert "7 of 7 windows at an input speed of 10.2 Hz" in err and "the model never saw" in err
    assert "healthy_3.csv (tachometer, --pulses-per-rev 2): a shaft speed of" in err
    assert "more than the checkpoint's TSA grid of 512 angle samples resolves" in err
    # a checkpoint whose grid holds the slow revolution predicts, and counts the unseen windows
    cfg = _cfg(tmp_path / "g", ["task=detection", "model=knn", "data=store", f"data.path={out}", "features=gear",
                                "features.gear.samples_per_rev=1024", "features.redundancy=none"])
    run(cfg, tmp_path / "g")
    args[2] = str(tmp_path / "g" / "checkpoints" / "best.ckpt")
    assert main([*args, "--pulses-per-rev", "2", str(rec)]) == 0
    assert json.loads(pred.read_text().splitlines()[-1])["summary"]["speed_unseen"] == 7
    assert "is it --pulses-per-rev 1?" in capsys.readouterr().err
