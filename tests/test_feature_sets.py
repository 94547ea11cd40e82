"""features.set=paper|gear|all through the split pass, the Dataset, training, inference and export."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_train import _cfg

from gearnet.features import compute_split_features
from gearnet.features.dataset import IndicatorDataset
from gearnet.features.feature_sets import feature_names, segment_shaft_hz, setup_feature_set
from gearnet.features.gear_metrics import GEAR_METRICS, GearSettings, compute_gear_metrics
from gearnet.features.indicators import INDICATORS, compute_indicators
from gearnet.store import SignalStore, SignalStoreWriter

FS = 25600.0
N = 2560
CLASSES = ["healthy", "broken"]


def _signal(rng, shaft_hz, broken):
    t = np.arange(N) / FS
    x = np.sin(2 * np.pi * 19 * shaft_hz * t) + 0.3 * rng.normal(size=N)
    if broken:  # one impulse per revolution
        x[(np.arange(0, N, FS / shaft_hz)).astype(int)] += 4.0
    return x


def write_store(path, *, speed_rpm=1200.0, attrs=None, per_run_speed=False):
    rng = np.random.default_rng(0)
    with SignalStoreWriter(path, fs_hz=FS, class_names=CLASSES, channel_names=["y"], segment_samples=N,
                           attrs=attrs) as w:
        for c in range(2):
            for r in range(5):
                rpm = 1200.0 * (1 + 0.02 * r) if per_run_speed else speed_rpm
                hz = rpm / 60 if np.isfinite(rpm) else 20.0
                x = np.stack([_signal(rng, hz, c == 1) for _ in range(3)])[:, None]
                w.append(x, label=c, fault=CLASSES[c], run_id=c * 5 + r, speed_rpm=rpm, load_nm=11.0,
                         source=f"run{c * 5 + r}", start_sample=np.arange(3) * N)
    return path


@pytest.fixture(scope="module")
def store_path(tmp_path_factory):
    return write_store(tmp_path_factory.mktemp("fs") / "gear.h5", per_run_speed=True)


def test_feature_names_of_each_set():
    assert feature_names("paper") == INDICATORS
    assert feature_names("gear") == GEAR_METRICS
    assert feature_names("all") == INDICATORS + GEAR_METRICS
    with pytest.raises(ValueError, match="features.set must be one of"):
        feature_names("tsa")


def test_split_features_of_every_set_use_each_segments_speed(store_path):
    store = SignalStore(store_path)
    idx = np.array([0, 4, 17, 29])
    paper = compute_split_features(store, idx, cache=False)
    gear = compute_split_features(store, idx, cache=False, feature_set="gear")
    both = compute_split_features(store, idx, cache=False, feature_set="all")
    assert paper.shape == (4, 1, 13) and gear.shape == (4, 1, 8) and both.shape == (4, 1, 21)
    np.testing.assert_array_equal(both, np.concatenate([paper, gear], -1))
    x = store.read(idx)
    hz = store.meta("speed_rpm")[idx] / 60.0
    np.testing.assert_allclose(gear, compute_gear_metrics(x, FS, hz), rtol=1e-12)
    np.testing.assert_allclose(paper, compute_indicators(x), rtol=1e-12)
    # a given speed overrides the store's
    fixed = compute_split_features(store, idx, cache=False, feature_set="gear", shaft_hz=20.0)
    np.testing.assert_allclose(fixed, compute_gear_metrics(x, FS, 20.0), rtol=1e-12)


def test_dataset_on_the_fly_equals_its_batched_path(store_path):
    mask = np.zeros((1, 21), bool)
    mask[0, [4, 13 + 1, 13 + 2]] = True  # kurtosis, fm4, na4
    ds = IndicatorDataset(store_path, np.arange(0, 30, 3), mask=mask, feature_set="all")
    X, y = ds.full_batch(cache=False)
    assert X.shape == (10, 3)
    for i in range(len(ds)):
        f, lab = ds[i]
        np.testing.assert_allclose(f.numpy(), X[i].numpy(), rtol=1e-6)
        assert int(lab) == int(y[i])
    with pytest.raises(ValueError, match=r"mask must have shape \[1, 8\]"):
        IndicatorDataset(store_path, mask=np.ones((1, 13), bool), feature_set="gear")


def test_missing_speed_and_unknown_rate_are_refused_with_what_to_set(tmp_path):
    no_speed = write_store(tmp_path / "nospeed.h5", speed_rpm=float("nan"))
    with pytest.raises(ValueError, match="no valid speed_rpm for segment 0.*data.shaft_hz"):
        compute_split_features(no_speed, feature_set="gear", cache=False)
    assert compute_split_features(no_speed, feature_set="gear", shaft_hz=20.0, cache=False).shape == (30, 1, 8)
    unknown_fs = write_store(tmp_path / "nofs.h5", attrs={"fs_hz_known": 0})
    with pytest.raises(ValueError, match=r"sampling rate of this store is unknown.*data.fs_hz"):
        compute_split_features(unknown_fs, feature_set="all", cache=False)
    # the paper's 13 do not need the rate
    assert compute_split_features(unknown_fs, cache=False).shape == (30, 1, 13)


def test_speed_estimated_per_recording_from_the_spectrum(tmp_path):
    path = write_store(tmp_path / "est.h5", speed_rpm=float("nan"))
    store = SignalStore(path)
    est = {"enabled": True, "min_hz": 15.0, "max_hz": 28.0}
    hz = segment_shaft_hz(store, estimate=est)
    # 3 segments of 0.1 s per recording: resolution fs / (3 N teeth) = 0.18 Hz
    np.testing.assert_allclose(hz, 20.0, atol=0.1)
    feature_set, gear, ref = setup_feature_set("gear", store, speed_estimate=est)
    assert feature_set == "gear" and gear == GearSettings()
    assert ref.source == "spectrum_estimate" and ref.pulses is None
    np.testing.assert_array_equal(ref.shaft_hz, hz)


def test_training_checkpoint_predict_and_export_with_the_all_set(tmp_path, store_path):
    from gearnet.cli import main
    from gearnet.deploy.export import export_pipeline
    from gearnet.deploy.pipeline import GearnetPipeline
    from gearnet.training.experiment import run

    cfg = _cfg(tmp_path, ["task=detection", "model=anfis", "data=store", f"data.path={store_path}",
                          "features=all", "features.k=2", "features.scaling=standard"])  # z-score reference below
    metrics = run(cfg, tmp_path)
    assert len(metrics["selected_features"]) == 2
    ckpt = tmp_path / "checkpoints" / "best.ckpt"
    pipe = GearnetPipeline.from_checkpoint(ckpt)
    assert pipe.feature_set == "all"
    assert pipe.shaft_hz == pytest.approx(20.8, rel=0.05)  # median training speed, 1200..1296 rpm
    payload = torch.load(ckpt, map_location="cpu", weights_only=False)["gearnet"]
    json.dumps({k: payload[k] for k in ("feature_set", "gear_settings", "shaft_hz", "mask")})  # plain values
    store = SignalStore(store_path)
    x = store.read(np.arange(6)).astype(np.float64)
    feats = pipe.features(torch.from_numpy(x)).detach().numpy()
    F = compute_split_features(store, np.arange(6), cache=False, feature_set="all", shaft_hz=pipe.shaft_hz)
    mask = np.asarray(payload["mask"])
    ref = (F[:, mask[:, 0], mask[:, 1]] - np.asarray(payload["feature_mean"])) / np.asarray(payload["feature_scale"])
    np.testing.assert_allclose(feats, ref, rtol=1e-6, atol=1e-9)
    # TorchScript keeps a dynamic batch; ONNX is refused with a message naming the alternative
    ts = export_pipeline(pipe, tmp_path / "m.pt", "torchscript")
    loaded = torch.jit.load(str(ts))
    xt = torch.from_numpy(x)
    np.testing.assert_allclose(loaded(xt[:5]).detach().numpy(), pipe(xt[:5]).detach().numpy(), rtol=1e-9, atol=1e-12)
    assert loaded(xt[:2]).shape == (2, 2)
    with pytest.raises(ValueError, match="ONNX export of a features.set=all checkpoint is not supported.*torchscript"):
        export_pipeline(pipe, tmp_path / "m.onnx", "onnx")
    assert not (tmp_path / "m.onnx").exists()
    # predict on a recording at a given shaft speed
    rec = tmp_path / "rec.npy"
    np.save(rec, np.concatenate([x[3, 0], x[4, 0]])[:, None])
    out = tmp_path / "pred.jsonl"
    assert main(["predict", "--checkpoint", str(ckpt), "--fs-hz", str(FS), "--shaft-hz", "20",
                 "--out", str(out), str(rec)]) == 0
    lines = [json.loads(s) for s in out.read_text().splitlines()]
    assert lines[-1]["summary"]["windows"] == 2
    assert main(["predict", "--checkpoint", str(ckpt), "--fs-hz", str(FS), "--shaft-hz", "-3", str(rec)]) == 2


def _sq_folder(root):
    """SpectraQuest-format stand-in (h/b30hzL.csv.gz, a1..a4) at 6 kHz: mesh tone of a 19-tooth gear
    on the 30 Hz shaft; the broken files add one impulse per revolution on a1."""
    import gzip

    root.mkdir()
    rng = np.random.default_rng(2)
    t = np.arange(4000) / 6000.0
    for prefix in ("h", "b"):
        for load in (0, 50):
            x = rng.normal(size=(4000, 4)) * 0.2 + np.sin(2 * np.pi * 570.0 * t)[:, None]
            if prefix == "b":
                x[::200, 0] += 3.0
            with gzip.open(root / f"{prefix}30hz{load}.csv.gz", "wt") as fh:
                fh.write("a1,a2,a3,a4\n")
                fh.writelines(",".join(f"{v:.6g}" for v in row) + "\n" for row in x)
    return root


def test_recording_without_rate_is_refused_and_runs_once_rate_and_speed_are_given(tmp_path):
    from gearnet.training.experiment import run

    root = _sq_folder(tmp_path / "sq")
    base = ["task=detection", "model=knn", "data=spectraquest", f"data.root={root}", "data.window_samples=512",
            "data.channels=[a1]", "features.set=gear", f"data.cache_dir={tmp_path / 'cache'}"]
    with pytest.raises(ValueError, match="sampling rate of this store is unknown.*data.fs_hz"):
        run(_cfg(tmp_path / "a", base), tmp_path / "a")
    # the plain top 3 (fm4, na4, er): on two tight classes every good separator has a pooled |r| > 0.95
    # with fm4, so features.redundancy=correlation would keep fm4 with two weak ones (k-NN 5/6);
    # within_class keeps the three (tests/test_redundancy.py)
    metrics = run(_cfg(tmp_path / "b", [*base, "data.fs_hz=6000", "data.shaft_hz=30",
                                        "features.gear.samples_per_rev=256", "features.redundancy=none"]),
                  tmp_path / "b")
    assert {f["name"] for f in metrics["selected_features"]} <= set(GEAR_METRICS)
    assert metrics["test"]["accuracy"] == 1.0  # one impulse per revolution: FM4 separates at once


def test_readme_gear_and_all_commands_run_on_the_default_simulated_data(tmp_path):
    """`python train.py features=gear` and `features=all` (docs/features.md) on the default simulated data
    (0.1 s segments, +-2 % speed: 1.96-2.04 revolutions per segment; they used to stop at the
    first segment below the nominal speed).  The TSA follows the simulated tachometer."""
    from gearnet.training.experiment import run

    store = tmp_path / "fast.h5"  # debug=fast: the default data settings, 26 segments per class
    for fset in ("gear", "all"):
        metrics = run(_cfg(tmp_path / fset, [f"features={fset}", f"data.path={store}", "model=knn"]), tmp_path / fset)
        assert metrics["feature_set"] == fset and metrics["speed_source"] == "tachometer"
        assert metrics["n_train"] + metrics["n_test"] == 6 * 26
