"""ANFISModule under Lightning, checkpoints and ``gearnet rules``."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader, TensorDataset

pl = pytest.importorskip("pytorch_lightning")

from gearnet.cli import main as cli_main  # noqa: E402
from gearnet.models import ANFISLayer, ANFISModule  # noqa: E402
from gearnet.models.anfis.rules_text import format_rules  # noqa: E402


def _data(seed, n=200):
    rng = np.random.default_rng(seed)
    y = np.repeat([0, 1], n // 2)
    X = np.column_stack([np.where(y == 0, rng.normal(-1, 0.3, n), rng.normal(1, 0.3, n)),
                         rng.normal(0, 1, n)])
    return torch.tensor(X, dtype=torch.float32), torch.tensor(y)


def _fit(tmp_path, learning, output_mode="classification", epochs=12):
    Xtr, ytr = _data(0)
    Xte, yte = _data(1)
    full = DataLoader(TensorDataset(Xtr, ytr), batch_size=len(Xtr) if learning == "hybrid" else 32,
                      shuffle=learning == "gradient")
    test = DataLoader(TensorDataset(Xte, yte), batch_size=64)
    meta = {"feature_names": ["rms", "crest_factor"], "feature_mean": [10.0, 3.0],
            "feature_scale": [2.0, 0.5], "class_names": ["healthy", "faulty"], "fs_hz": 20000.0}
    module = ANFISModule(2, 2, output_mode=output_mode, learning=learning, metadata=meta,
                         lr=0.05 if learning == "gradient" else 0.1)
    logger = pl.loggers.TensorBoardLogger(str(tmp_path), name="anfis")
    ckpt_cb = pl.callbacks.ModelCheckpoint(dirpath=str(tmp_path / "ckpt"), monitor="val/loss",
                                           save_top_k=1)
    trainer = pl.Trainer(max_epochs=epochs, logger=logger, callbacks=[ckpt_cb],
                         enable_progress_bar=False, enable_model_summary=False,
                         accelerator="cpu", deterministic=True)
    trainer.fit(module, full, test)
    fit_metrics = dict(trainer.callback_metrics)
    trainer.test(module, test, verbose=False)
    module.fit_metrics = {**fit_metrics, **trainer.callback_metrics}
    return module, trainer, ckpt_cb, (Xte, yte)


@pytest.mark.parametrize("learning,output_mode", [("hybrid", "classification"),
                                                  ("hybrid", "regression"),
                                                  ("gradient", "classification")])
def test_module_trains_logs_and_checkpoints(tmp_path, learning, output_mode):
    module, trainer, ckpt_cb, (Xte, yte) = _fit(tmp_path, learning, output_mode)
    m = module.fit_metrics
    for key in ("train/loss", "train/acc", "val/loss", "val/acc", "val/f1", "test/acc",
                "test/f1"):
        assert key in m, key
    assert float(m["test/acc"]) >= 0.98
    cm = module.test_confusion_matrix
    assert cm.shape == (2, 2) and cm.sum() == len(yte)
    # test/acc agrees with the confusion matrix and with an independent count
    pred = module.predict_classes(Xte.double()).numpy()
    assert np.trace(cm) == int((pred == yte.numpy()).sum())
    assert float(m["test/acc"]) == pytest.approx(np.trace(cm) / cm.sum())
    ck = torch.load(ckpt_cb.best_model_path, weights_only=False)
    g = ck["gearnet"]
    assert g["feature_names"] == ["rms", "crest_factor"] and g["fs_hz"] == 20000.0
    layer = ANFISLayer.from_dict(g["anfis"])
    assert layer.n_outputs == (2 if output_mode == "classification" else 1)
    # the checkpointed module restores to the same predictions
    restored = ANFISModule.load_from_checkpoint(ckpt_cb.best_model_path)
    assert restored.metadata["class_names"] == ["healthy", "faulty"]
    assert torch.equal(restored.layer(Xte.double()), layer(Xte.double()))


def test_tensorboard_has_figures_text_and_hparams(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    module, trainer, _, _ = _fit(tmp_path, "hybrid", epochs=3)
    ea = EventAccumulator(trainer.logger.log_dir, size_guidance={"images": 0, "tensors": 0})
    ea.Reload()
    images = set(ea.Tags()["images"])
    assert {"anfis/membership_functions_before", "anfis/membership_functions_after",
            "anfis/confusion_matrix"} <= images
    assert "anfis/rules/text_summary" in ea.Tags()["tensors"]
    assert "train/loss" in ea.Tags()["scalars"]


def test_rules_text_in_feature_units():
    layer = ANFISLayer(2, 1, n_mfs=2)
    with torch.no_grad():
        layer.centres.copy_(torch.tensor([[-1.0, 1.0], [-1.0, 1.0]]))
        layer.log_sigma.zero_()
        layer.consequents.zero_()
        layer.consequents[0, 3] = torch.tensor([2.0, 0.0, 1.0])  # rule (high, high)
    text = format_rules({"anfis": layer.to_dict(), "feature_names": ["rms", "cf"],
                         "feature_mean": [10.0, 3.0], "feature_scale": [2.0, 0.5],
                         "output_mode": "regression", "class_codes": [2.0, 10.0],
                         "class_names": ["healthy", "faulty"]})
    # rms MFs at 10 -/+ 2 = 8 (low) and 12 (high), sigma 2; cf at 2.5 and 3.5, sigma 0.5
    assert "rms: low (centre 8, sigma 2); high (centre 12, sigma 2)" in text
    assert "cf: low (centre 2.5, sigma 0.5); high (centre 3.5, sigma 0.5)" in text
    # y = 2 (rms - 10)/2 + 1 = 1 * rms - 9
    assert "R4: IF rms is high AND cf is high THEN y = -9 + 1*rms + 0*cf" in text
    assert "R1: IF rms is low AND cf is low THEN y = 0 + 0*rms + 0*cf" in text
    assert "healthy = 2" in text


def test_gearnet_rules_command(tmp_path, capsys):
    _, _, ckpt_cb, _ = _fit(tmp_path, "hybrid", epochs=3)
    assert cli_main(["rules", ckpt_cb.best_model_path]) == 0
    out = capsys.readouterr().out
    assert "IF rms is low AND crest_factor is" in out and "score(faulty)" in out
    assert cli_main(["rules", str(tmp_path / "missing.ckpt")]) == 2
    bad = tmp_path / "bad.ckpt"
    torch.save({"state_dict": {}}, bad)
    assert cli_main(["rules", str(bad)]) == 2
    assert "no 'gearnet' entry" in capsys.readouterr().err
