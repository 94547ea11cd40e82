"""task=novelty end to end on a small store: the run folder, its metrics against the deploy pipeline's own
scores, predict on a clear healthy and a clear faulty recording, export against the eager score, config errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import open_dict
from scipy.spatial.distance import mahalanobis

from gearnet.config import compose
from gearnet.store import SignalStore, SignalStoreWriter
from gearnet.training.experiment import run

CLASSES = ["healthy", "broken", "wear"]
FS, S = 25600.0, 512


def _window(c: int, rng) -> np.ndarray:
    t = np.arange(S) / FS
    x = (1 + 0.3 * c) * np.sin(2 * np.pi * 380 * t)[None, :] + rng.standard_normal((1, S)) * 0.05 * (1 + c)
    if c == 1:
        x[:, ::128] += 4.0
    return x


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """Healthy: 8 runs x 5 windows; two faults: 3 runs x 5 each."""
    path = tmp_path_factory.mktemp("nov") / "nov.h5"
    rng = np.random.default_rng(0)
    run_id = 0
    with SignalStoreWriter(path, fs_hz=FS, class_names=CLASSES, channel_names=["y1"], segment_samples=S) as w:
        for c, n_runs in ((0, 8), (1, 3), (2, 3)):
            for _ in range(n_runs):
                w.append(np.stack([_window(c, rng) for _ in range(5)]), label=c, fault=CLASSES[c], run_id=run_id,
                         speed_rpm=1200.0, load_nm=11.0)
                run_id += 1
    return path


def _cfg(tmp_path, overrides):
    cfg = compose(["debug=fast", "task=novelty", *overrides], return_hydra_config=True)
    with open_dict(cfg):
        cfg.paths.output_dir = str(tmp_path)
        cfg.hydra.runtime.output_dir = str(tmp_path)
    HydraConfig.instance().set_config(cfg)
    with open_dict(cfg):
        del cfg["hydra"]
    return cfg


@pytest.fixture(scope="module")
def novelty_run(tmp_path_factory, store):
    out = tmp_path_factory.mktemp("run")
    cfg = _cfg(out, ["data=store", f"data.path={store}", "data.protocol=stratified",
                     "task.novelty.false_alarm_rate=0.05"])
    return out, run(cfg, out)


@pytest.mark.filterwarnings("ignore:`torch.jit.load` is deprecated:DeprecationWarning")
def test_novelty_run_folder_metrics_predict_and_export(novelty_run, store, tmp_path):
    from gearnet.deploy.checkpoints import safe_load_checkpoint
    from gearnet.deploy.export import export_pipeline
    from gearnet.deploy.pipeline import GearnetPipeline
    from gearnet.deploy.recording import predict_recording

    out, metrics = novelty_run
    for name in ("metrics.json", "split.json", "novelty_scores.png", "checkpoints/best.ckpt", "config_resolved.yaml"):
        assert (out / name).is_file(), name
    saved = json.loads((out / "metrics.json").read_text())
    assert saved == json.loads(json.dumps(metrics))
    nov = saved["novelty"]
    for key in ("false_alarm_rate", "detection_rate", "detection_rate_by_class", "balanced_accuracy", "threshold",
                "threshold_rule", "n_fit", "n_threshold", "target_false_alarm_rate"):
        assert key in nov, key
    split = json.loads((out / "split.json").read_text())
    st = SignalStore(store)
    labels = st.labels
    train, test = np.asarray(split["train"]), np.asarray(split["test"])
    assert nov["n_fit"] == nov["n_threshold"] == int((labels[train] == 0).sum())  # healthy training rows only
    assert nov["threshold_rule"].startswith("empirical")  # 0.05 needs 19 scores: there are more

    # the checkpoint loads with the safe loader and scores the raw test windows itself: the same rates
    assert "oneclass" in safe_load_checkpoint(out / "checkpoints" / "best.ckpt")["gearnet"]
    pipe = GearnetPipeline.from_checkpoint(out / "checkpoints" / "best.ckpt")
    W = np.stack([st.read(int(i)) for i in test])
    got = pipe.predict_windows(W)
    flagged = got.score > nov["threshold"]
    healthy = labels[test] == 0
    assert flagged[healthy].mean() == pytest.approx(nov["false_alarm_rate"])
    assert flagged[~healthy].mean() == pytest.approx(nov["detection_rate"])
    assert nov["detection_rate_by_class"]["broken"] == 1.0  # 4-unit spikes: nothing healthy is like them
    assert saved["test"]["balanced_accuracy"] == pytest.approx(nov["balanced_accuracy"])

    # the score is T^2: SciPy's squared Mahalanobis distance with the checkpoint's mean and precision
    state = safe_load_checkpoint(out / "checkpoints" / "best.ckpt")["gearnet"]["oneclass"]
    z = got.inputs[0]
    assert got.score[0] == pytest.approx(mahalanobis(z, state["mean"], np.asarray(state["precision"])) ** 2,
                                         rel=1e-9)

    # predict: a clear healthy recording below the threshold, a broken one above
    rng = np.random.default_rng(11)
    for c, want in ((0, "healthy"), (1, "anomalous")):
        f = tmp_path / f"rec{c}.npy"
        np.save(f, np.concatenate([_window(c, rng) for _ in range(3)], axis=1).T)
        records, summary = predict_recording(pipe, f, fs_hz=FS)
        assert [r["prediction"] for r in records] == [want] * 3
        assert all((r["score"] > nov["threshold"]) == (want == "anomalous") for r in records)
        assert "probabilities" not in records[0] and summary["summary"]["majority"] == want

    # export: TorchScript gives the eager score
    path = export_pipeline(pipe, tmp_path / "nov.pt", "torchscript")
    extra = {"gearnet.json": ""}
    loaded = torch.jit.load(str(path), _extra_files=extra)
    assert json.loads(extra["gearnet.json"])["threshold"] == pytest.approx(nov["threshold"])
    with torch.no_grad():
        exported = loaded(torch.as_tensor(W)).numpy()
    assert exported.shape == (len(W), 1)
    np.testing.assert_allclose(exported[:, 0], got.score, rtol=1e-9)


@pytest.mark.filterwarnings("ignore:no signature found:UserWarning")
def test_novelty_onnx_matches_eager(novelty_run, store, tmp_path):
    pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    from gearnet.deploy.export import export_pipeline
    from gearnet.deploy.pipeline import GearnetPipeline

    out, _ = novelty_run
    pipe = GearnetPipeline.from_checkpoint(out / "checkpoints" / "best.ckpt")
    st = SignalStore(store)
    W = np.stack([st.read(i) for i in range(0, len(st), 7)])
    path = export_pipeline(pipe, tmp_path / "nov.onnx", "onnx")
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = sess.run(["score"], {"windows": W.astype(np.float64)})[0]
    np.testing.assert_allclose(got[:, 0], pipe.predict_windows(W).score, rtol=1e-9)


@pytest.mark.parametrize(("override", "match"), [
    ("task.novelty.false_alarm_rate=1.5", r"task\.novelty\.false_alarm_rate=1\.5: expected a false-alarm rate"),
    ("task.novelty.threshold_fraction=0.9", r"task\.novelty\.threshold_fraction=0\.9"),
    ("task.novelty.shrinkage=oas", r"task\.novelty\.shrinkage='oas'"),
])
def test_novelty_config_errors(tmp_path, store, override, match):
    cfg = _cfg(tmp_path, ["data=store", f"data.path={store}", override])
    with pytest.raises(ValueError, match=match):
        run(cfg, tmp_path)
    assert not (tmp_path / "metrics.json").exists()
