"""model=cnn_anfis and model=cnn end to end: run folder, checkpoint (weights_only), predict,
export (TorchScript and ONNX equal to predict), rules, tuning, refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_train import _cfg

from gearnet.cli import main
from gearnet.store import SignalStore, SignalStoreWriter
from gearnet.training.experiment import run

CLASSES = ["healthy", "broken", "crack"]
N = 2560  # 0.1 s at 25.6 kHz: 2 revolutions at 1200 rpm


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """Three classes, 6 runs x 4 segments: amplitude, a once-per-revolution impulse, noise."""
    path = tmp_path_factory.mktemp("sigstore") / "sig.h5"
    rng = np.random.default_rng(3)
    t = np.arange(N) / 25600.0
    with SignalStoreWriter(path, fs_hz=25600.0, class_names=CLASSES, channel_names=["y1"], segment_samples=N) as w:
        for c in range(3):
            for r in range(6):
                x = ((1 + 0.2 * c) * np.sin(2 * np.pi * 380 * t)[None, None, :]
                     + rng.standard_normal((4, 1, N)) * 0.1 * (1 + c))
                if c == 1:
                    x[:, :, 300::1280] += 4.0
                w.append(x, label=c, fault=CLASSES[c], run_id=c * 6 + r, speed_rpm=1200.0, load_nm=11.0)
    return path


def _run(tmp_path_factory, store, name, overrides):
    out = tmp_path_factory.mktemp(name)
    cfg = _cfg(out, [f"model={name.split('-')[0]}", "data=store", f"data.path={store}", "trainer.max_epochs=8",
                     *overrides])
    return cfg, out, run(cfg, out)


@pytest.fixture(scope="module")
def anfis_run(tmp_path_factory, store):
    return _run(tmp_path_factory, store, "cnn_anfis", [])


@pytest.fixture(scope="module")
def cnn_run(tmp_path_factory, store):
    return _run(tmp_path_factory, store, "cnn", [])


@pytest.fixture(scope="module")
def angle_run(tmp_path_factory, store):
    return _run(tmp_path_factory, store, "cnn_anfis-angle", ["model.input=angle", "model.hybrid=true"])


@pytest.mark.parametrize("which", ["anfis_run", "cnn_run", "angle_run"])
def test_run_folder_metrics_and_weights_only_checkpoint(which, request):
    cfg, out, metrics = request.getfixturevalue(which)
    for name in ("metrics.json", "split.json", "confusion_matrix.csv", "config_resolved.yaml"):
        assert (out / name).is_file(), name
    assert list((out / "tensorboard").glob("events.out.tfevents.*"))
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["model"] == cfg.model.name and saved["selected_features"] == []
    assert saved["input"] == cfg.model.input and saved["best_checkpoint"] == "checkpoints/best.ckpt"
    cm = np.array(saved["test"]["confusion_matrix"])
    assert cm.sum() == saved["n_test"] and saved["test"]["accuracy"] == pytest.approx(np.trace(cm) / cm.sum())
    ckpt = torch.load(out / "checkpoints" / "best.ckpt", map_location="cpu", weights_only=True)  # no unpickling of code
    meta = ckpt["gearnet"]
    assert meta["signal_model"]["arch"] == cfg.model.name
    assert meta["class_names"] == CLASSES and len(meta["input_mean"]) == 1
    assert len(meta["feature_stats"]["min"]) == (4 if cfg.model.name == "cnn_anfis" else 100)
    if cfg.model.name == "cnn_anfis":
        assert len(saved["learned_features"]) == 4
        assert [e["feature"] for e in saved["learned_features"]] == [f"feature {j}" for j in range(1, 5)]
        assert meta["learned_features"] == saved["learned_features"]


def test_same_split_as_the_indicator_models(anfis_run, tmp_path, store):
    cfg, out, _ = anfis_run
    base = _cfg(tmp_path, ["model=knn", "data=store", f"data.path={store}"])
    run(base, tmp_path)
    assert json.loads((tmp_path / "split.json").read_text()) == json.loads((out / "split.json").read_text())


@pytest.mark.parametrize("which", ["anfis_run", "cnn_run", "angle_run"])
def test_predict_reproduces_the_runs_test_confusion_matrix(which, request, store, tmp_path, capsys):
    cfg, out, metrics = request.getfixturevalue(which)
    split = json.loads((out / "split.json").read_text())
    s = SignalStore(store)
    windows = s.read(np.asarray(split["test"]))
    rec = tmp_path / "test_windows.npy"
    np.save(rec, np.concatenate(list(windows), axis=1).T)  # back to back: [n * S, C]
    assert main(["predict", "--checkpoint", str(out / "checkpoints" / "best.ckpt"), "--fs-hz", "25600", str(rec)]) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    pred = [CLASSES.index(r["prediction"]) for r in lines[:-1]]
    true = s.labels[np.asarray(split["test"])]
    cm = np.zeros((3, 3), int)
    np.add.at(cm, (true, pred), 1)
    assert cm.tolist() == metrics["test"]["confusion_matrix"]
    assert lines[-1]["summary"]["windows"] == len(split["test"])


@pytest.mark.parametrize("which", ["anfis_run", "cnn_run", "angle_run"])
def test_torchscript_and_onnx_exports_equal_predict(which, request, store, tmp_path, capsys):
    import onnxruntime as ort

    from gearnet.deploy.signal_pipeline import load_pipeline

    _, out, _ = request.getfixturevalue(which)
    ckpt = str(out / "checkpoints" / "best.ckpt")
    pipeline = load_pipeline(ckpt)
    x = SignalStore(store).read(np.arange(0, 72, 5)).astype(np.float64)
    expected = pipeline.predict_proba(x)
    for fmt, name in (("torchscript", "m.pt"), ("onnx", "m.onnx")):
        path = tmp_path / name
        assert main(["export", "--checkpoint", ckpt, "--format", fmt, "--out", str(path)]) == 0
        if fmt == "onnx":
            got = ort.InferenceSession(str(path)).run(None, {"windows": x})[0]
        else:
            with torch.no_grad():
                got = torch.jit.load(str(path))(torch.as_tensor(x)).numpy()
        assert got.shape == expected.shape
        # float32 trunk: ONNX Runtime's convolutions round differently from torch's
        np.testing.assert_allclose(got, expected, atol=1e-5, rtol=0)
        np.testing.assert_array_equal(got.argmax(1), expected.argmax(1))
        # one NaN sample: every probability of that window is NaN (no class), the others unchanged
        bad = x[:3].copy()
        bad[1, 0, 100] = np.nan
        longer = np.zeros((1, 1, N + 440))  # 3000 samples for a 2560-sample checkpoint
        if fmt == "onnx":
            sess = ort.InferenceSession(str(path))
            p = sess.run(None, {"windows": bad})[0]
            with pytest.raises(Exception, match=f"index: 2 Got: {N + 440} Expected: {N}"):
                sess.run(None, {"windows": longer})
        else:
            module = torch.jit.load(str(path))
            with torch.no_grad():
                p = module(torch.as_tensor(bad)).numpy()
            with pytest.raises(torch.jit.Error, match=rf"windows must be \[batch, 1, {N}\].*got \[1, 1, {N + 440}\]"):
                module(torch.as_tensor(longer))
        assert np.isnan(p[1]).all() and np.isfinite(p[[0, 2]]).all()
        np.testing.assert_allclose(p[[0, 2]], expected[:3][[0, 2]], atol=1e-5, rtol=0)
    assert "wrote" in capsys.readouterr().out


def test_rules_name_the_learned_features(anfis_run, cnn_run, capsys):
    _, out, metrics = anfis_run
    assert main(["rules", str(out / "checkpoints" / "best.ckpt"), "--max-rules", "2"]) == 0
    text = capsys.readouterr().out
    first = metrics["learned_features"][0]
    assert f"feature 1 ~ {first['tracks']} (r = {first['r']:.2f})" in text
    assert "16 rules (grid)" in text and "R2: IF" in text and "R3: IF" not in text
    assert main(["rules", str(cnn_run[1] / "checkpoints" / "best.ckpt")]) == 2
    assert "rules exist for ANFIS heads only" in capsys.readouterr().err


def test_angle_run_draws_where_in_the_revolution_features_respond(angle_run):
    _, out, _ = angle_run
    assert (out / "feature_angle_map.png").stat().st_size > 10_000


def test_predict_on_an_angle_checkpoint_takes_another_shaft_speed(angle_run, store):
    from gearnet.deploy.signal_pipeline import load_pipeline

    _, out, _ = angle_run
    pipeline = load_pipeline(out / "checkpoints" / "best.ckpt")
    assert pipeline.shaft_hz == pytest.approx(20.0)
    x = SignalStore(store).read(np.arange(6)).astype(np.float64)
    p20 = pipeline.predict_proba(x)
    pipeline.set_shaft_hz(20.3)
    assert not np.allclose(pipeline.predict_proba(x), p20)
    with pytest.raises(ValueError, match="model.input=angle"):
        pipeline.set_shaft_hz(9.0)  # a window then holds less than the checkpoint's 2 revolutions


def test_predict_windows_of_a_signal_checkpoint_flags_flat_channels_and_refuses_pulses(angle_run, store):
    """The predict command's batched path on a signal checkpoint: the probabilities of
    predict_proba, a constant channel flagged as flat, and tachometer pulses refused for an
    angle-domain input (it resamples at one shaft speed; ignoring the pulses would be silent)."""
    from gearnet.deploy.signal_pipeline import load_pipeline

    _, out, _ = angle_run
    pipeline = load_pipeline(out / "checkpoints" / "best.ckpt")
    x = SignalStore(store).read(np.arange(4)).astype(np.float64)
    x[1, 0] = 0.25  # a dead sensor in window 1
    res = pipeline.predict_windows(x, batch_size=3)
    # float32 network: another batch size changes the last bits only
    np.testing.assert_allclose(res.proba, pipeline.predict_proba(x), rtol=0, atol=1e-6)
    assert res.flat[:, 0].tolist() == [False, True, False, False]
    with pytest.raises(ValueError, match="not at tachometer pulses"):
        pipeline.predict_windows(x, pulses=[np.array([0.0, 0.05])] * 4)


def test_tuning_searches_the_grid_on_the_training_split(tmp_path, store):
    cfg = _cfg(tmp_path, ["model=cnn", "data=store", f"data.path={store}", "trainer.max_epochs=2", "model.tune=true",
                          "model.tune_grid.lr=[0.001,0.003]", "model.tune_grid.dropout=[0.0]"])
    metrics = run(cfg, tmp_path)
    assert metrics["best_params"]["lr"] in (0.001, 0.003)
    assert metrics["tuning"]["candidates"] == 2 and metrics["tuning"]["folds"] == 3


@pytest.mark.parametrize("override,message", [
    ("model.input=spectrum", "model.input='spectrum': expected one of"),
    ("model.lr=0", "model.lr=0: expected a number > 0"),
    ("+model.hybrid=true", "model.hybrid=True: expected false"),
    ("model.class_weight=balanced", "cnn takes no class weights"),
])
def test_bad_settings_are_one_line_errors_naming_the_key(tmp_path, store, override, message):
    cfg = _cfg(tmp_path, ["model=cnn", "data=store", f"data.path={store}", override])
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        run(cfg, tmp_path)


def test_angle_input_on_a_store_of_unknown_rate_is_refused(tmp_path):
    path = tmp_path / "norate.h5"
    with SignalStoreWriter(path, fs_hz=1.0, class_names=["healthy", "broken"], channel_names=["a1"],
                           segment_samples=1024, attrs={"fs_hz_known": 0}) as w:
        for c in range(2):
            for r in range(3):
                w.append(np.random.default_rng(r).normal(size=(2, 1, 1024)), label=c, fault=["healthy", "broken"][c],
                         run_id=c * 3 + r, speed_rpm=1800.0)
    cfg = _cfg(tmp_path, ["model=cnn_anfis", "data=store", f"data.path={path}", "model.input=angle"])
    with pytest.raises(ValueError, match="needs the sampling rate.*model.input=raw"):
        run(cfg, tmp_path)


def test_accelerator_auto_trains_on_whatever_device_there_is(tmp_path, store):
    cfg = _cfg(tmp_path, ["model=cnn", "data=store", f"data.path={store}", "trainer.max_epochs=1",
                          "trainer.accelerator=auto"])
    metrics = run(cfg, tmp_path)
    assert 0.0 <= metrics["test"]["accuracy"] <= 1.0


def test_report_pairs_the_signal_models_with_the_indicator_models(tmp_path, store):
    from gearnet.training.reports.intervals import paired_difference
    from gearnet.training.reports.sweep import format_difference, write_report

    for model in ("anfis", "cnn_anfis", "cnn", "knn"):
        out = tmp_path / "sweep" / model
        cfg = _cfg(out, [f"model={model}", "data=store", f"data.path={store}", "evaluation.repeats=2",
                         "trainer.max_epochs=2"])
        run(cfg, out)
    md = write_report(tmp_path / "sweep")["markdown"]
    # one row (k = 3 of the indicator models) holds all four models, and no column of settings
    # that only the signal models have (hybrid is cnn_anfis's alone)
    assert "| k | anfis | cnn | cnn_anfis | knn |" in md
    reps = {m: json.loads((tmp_path / "sweep" / m / "metrics.json").read_text())["repeats"]
            for m in ("anfis", "cnn_anfis", "knn")}
    assert [r["test_split_sha1"] for r in reps["anfis"]] == [r["test_split_sha1"] for r in reps["cnn_anfis"]]
    acc = {m: [r["accuracy"] for r in v] for m, v in reps.items()}
    assert "cnn_anfis minus each other model, accuracy" in md
    assert format_difference(paired_difference(acc["cnn_anfis"], acc["anfis"]), "cnn_anfis") in md
    assert format_difference(paired_difference(acc["anfis"], acc["cnn_anfis"])) in md
    assert "| cnn_anfis | — |" in md  # All runs: the signal model has no k


def test_untuned_signal_models_sit_beside_tuned_indicator_models_of_any_scaling(tmp_path):
    from gearnet.training.reports.sweep import write_report

    def fake(folder, model, tuned, scaling, accs, learned=False):
        reps = [{"repeat": r, "seed": 42 + r, "test_split_sha1": f"s{r}", "accuracy": a, "balanced_accuracy": a,
                 "macro_f1": a} for r, a in enumerate(accs)]
        m = {"task": "detection", "model": model, "protocol": "stratified", "data": "d", "segment_samples": 2048,
             "channels": ["a1"], "scaling": scaling, "tuned": tuned, "class_weight": None, "train_time_s": 1.0,
             "selected_features": [] if learned else [{"name": n} for n in ("rms", "kurtosis", "std")],
             "test": {"accuracy": accs[0], "balanced_accuracy": accs[0], "macro_f1": accs[0]}, "repeats": reps}
        if learned:
            m |= {"input": "raw", "hybrid": False}
        (tmp_path / folder).mkdir(parents=True)
        (tmp_path / folder / "metrics.json").write_text(json.dumps(m))

    fake("a", "anfis", True, "quantile", [0.9, 0.8, 0.85])
    fake("b", "anfis", True, "robust", [0.7, 0.8, 0.75])
    fake("c", "cnn_anfis", False, "input z-score", [1.0, 0.9, 0.95], learned=True)
    md = write_report(tmp_path)["markdown"]
    table = md.split("Test accuracy by model")[1].split("\n\n")[1]
    assert table.splitlines()[0] == "| k | scaling | anfis | cnn_anfis |"
    assert len(table.splitlines()) == 4  # quantile and robust rows, each with the cnn_anfis cell
    assert all("0.950 ±" in line for line in table.splitlines()[2:])
    from gearnet.training.reports.intervals import paired_difference
    from gearnet.training.reports.sweep import format_difference

    for ref in ([0.9, 0.8, 0.85], [0.7, 0.8, 0.75]):  # the pairs of either scaling's row
        d = paired_difference([1.0, 0.9, 0.95], ref)
        assert f"| {format_difference(d, 'cnn_anfis')} |" in md
