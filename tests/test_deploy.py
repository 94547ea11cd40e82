"""SVM, k-NN and RF runs write checkpoints (skops, weights_only-loadable) that drive predict/export."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_evaluation import small_store  # noqa: F401  (fixture)
from test_train import _cfg

from gearnet.cli import main
from gearnet.store import SignalStore
from gearnet.training.data import prepare_data
from gearnet.training.experiment import experiment_settings, make_estimator, prepare_settings, run


@pytest.fixture(scope="module")
def svm_run(tmp_path_factory, small_store):  # noqa: F811
    out = tmp_path_factory.mktemp("svm_run")
    cfg = _cfg(out, ["model=svm", "model.estimator.C=10.0", "data=store", f"data.path={small_store}"])
    run(cfg, out)
    return cfg, out


def test_sklearn_checkpoint_loads_weights_only_with_the_inference_metadata(svm_run):
    cfg, out = svm_run
    ckpt = torch.load(out / "checkpoints" / "best.ckpt", weights_only=True)
    meta = ckpt["gearnet"]
    assert meta["sklearn"]["class"] == "sklearn.svm._classes.SVC"
    assert isinstance(meta["sklearn"]["data"], bytes)
    for key in ("feature_names", "channels", "mask", "feature_mean", "feature_scale", "class_names",
                "fs_hz", "segment_samples", "indicator_settings", "scaling"):
        assert key in meta, key
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["best_checkpoint"] == "checkpoints/best.ckpt"
    assert meta["class_names"] == metrics["class_names"]


def test_predict_from_svm_checkpoint_equals_the_in_process_svm(tmp_path, svm_run, small_store, capsys):  # noqa: F811
    cfg, out = svm_run
    # the in-process SVM: same data preparation and seed as the run, fitted here again
    data = prepare_data(prepare_settings(cfg), seed=int(cfg.seed))
    svm = make_estimator(experiment_settings(cfg).model, data.seed).fit(data.X_train, data.y_train)
    expected = svm.predict(data.X_test)
    store = SignalStore(small_store)
    windows = store.read(np.asarray(data.split.test))  # [n, C, S], the same windows, in order
    rec = tmp_path / "test_windows.npy"
    np.save(rec, np.concatenate(list(windows), axis=1).T)  # back to back: [n * S, C]
    assert main(["predict", "--checkpoint", str(out / "checkpoints" / "best.ckpt"), "--fs-hz",
                 str(store.fs_hz), str(rec)]) == 0
    lines = [json.loads(s) for s in capsys.readouterr().out.splitlines()]
    got = [data.class_names.index(r["prediction"]) for r in lines[:-1]]
    assert len(got) == len(expected)
    np.testing.assert_array_equal(got, expected)
    assert len(set(expected)) > 1  # the comparison is not between two constant answers


@pytest.mark.parametrize("model", ["knn", "rf"])
def test_knn_and_rf_checkpoints_predict_like_their_estimator(tmp_path, small_store, model):  # noqa: F811
    from gearnet.deploy.pipeline import GearnetPipeline

    cfg = _cfg(tmp_path, [f"model={model}", "data=store", f"data.path={small_store}", "features.scaling=log"])
    run(cfg, tmp_path)
    pipe = GearnetPipeline.from_checkpoint(tmp_path / "checkpoints" / "best.ckpt")
    data = prepare_data(prepare_settings(cfg), seed=int(cfg.seed))
    est = make_estimator(experiment_settings(cfg).model, data.seed).fit(data.X_train, data.y_train)
    W = SignalStore(small_store).read(np.asarray(data.split.test))
    proba = pipe.predict_proba(W)
    np.testing.assert_allclose(proba, est.predict_proba(data.X_test), atol=1e-12)
    np.testing.assert_array_equal(proba.argmax(1), est.predict(data.X_test))


def test_unreadable_sklearn_model_is_a_one_line_error(tmp_path, svm_run, capsys):
    _, out = svm_run
    ckpt = torch.load(out / "checkpoints" / "best.ckpt", weights_only=True)
    ckpt["gearnet"]["sklearn"]["data"] = b"PK\x03\x04 not a skops file"
    bad = tmp_path / "bad.ckpt"
    torch.save(ckpt, bad)
    assert main(["predict", "--checkpoint", str(bad), "--fs-hz", "1", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert f"checkpoint {bad}: the sklearn.svm._classes.SVC model cannot be read" in err
    # a model that holds a type outside the allow-list is refused by name, not unpickled
    import os

    import skops.io as sio
    from sklearn.preprocessing import FunctionTransformer

    ckpt["gearnet"]["sklearn"]["data"] = sio.dumps(FunctionTransformer(os.system))
    torch.save(ckpt, bad)
    assert main(["predict", "--checkpoint", str(bad), "--fs-hz", "1", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "outside gearnet's allow-list" in err and "posix.system" in err


@pytest.mark.parametrize("model", ["svm", "knn", "rf"])
def test_onnx_export_of_sklearn_checkpoints_matches_the_eager_pipeline(tmp_path, small_store, model, capsys,  # noqa: F811
                                                                      monkeypatch):
    pytest.importorskip("skl2onnx")
    ort = pytest.importorskip("onnxruntime")
    import gearnet.deploy.export as export
    from gearnet.deploy.pipeline import GearnetPipeline

    cfg = _cfg(tmp_path, [f"model={model}", "data=store", f"data.path={small_store}", "features.scaling=robust"])
    run(cfg, tmp_path)
    ckpt = tmp_path / "checkpoints" / "best.ckpt"
    out = tmp_path / "m.onnx"
    pipe = GearnetPipeline.from_checkpoint(ckpt)
    # slices of 5 windows: the 15 below run as a Scan over 3 slices, 7 through the Loop
    monkeypatch.setattr(export, "EXPORT_CHUNK_SAMPLES", 5 * len(pipe.channels) * pipe.segment_samples)
    assert main(["export", "--checkpoint", str(ckpt), "--format", "onnx", "--out", str(out)]) == 0
    W = SignalStore(small_store).read(np.arange(0, 72, 5))
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    for part in (W, W[:7]):
        got = sess.run(["probabilities"], {"windows": part.astype(np.float64)})[0]
        np.testing.assert_allclose(got, pipe.predict_proba(part), atol=1e-6)
        np.testing.assert_array_equal(got.argmax(1), pipe.predict_proba(part).argmax(1))
    bad = W[:7].astype(np.float64)
    bad[2, 0, 5] = np.nan  # a random forest or an SVM's label would give a finite "class" for it
    got = sess.run(["probabilities"], {"windows": bad})[0]
    assert np.isnan(got[2]).all() and np.isfinite(np.delete(got, 2, axis=0)).all()
    # TorchScript cannot hold a scikit-learn model: refused by name
    capsys.readouterr()
    assert main(["export", "--checkpoint", str(ckpt), "--format", "torchscript", "--out", str(tmp_path / "m.pt")]) == 2
    err = capsys.readouterr().err
    assert "holds a scikit-learn model (sklearn." in err and "use --format onnx" in err


def test_rules_of_a_baseline_checkpoint_is_a_clear_error(svm_run, capsys):
    _, out = svm_run
    assert main(["rules", str(out / "checkpoints" / "best.ckpt")]) == 2
    assert "holds a sklearn.svm._classes.SVC model; rules exist for ANFIS checkpoints only" in capsys.readouterr().err
