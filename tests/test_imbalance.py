"""Imbalance: balanced accuracy and macro-F1 beside accuracy, class_weight=balanced, the 2/10 rule."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_evaluation import small_store  # noqa: F401  (fixture)
from test_train import _cfg

from gearnet.models import targets
from gearnet.training.experiment import run


def test_detection_reports_balanced_accuracy_and_macro_f1(tmp_path, small_store):  # noqa: F811
    cfg = _cfg(tmp_path, ["task=detection", "model=svm", "model.class_weight=balanced", "data=store",
                          f"data.path={small_store}"])
    run(cfg, tmp_path)
    t = json.loads((tmp_path / "metrics.json").read_text())["test"]
    cm = np.array(t["confusion_matrix"], dtype=float)
    recall = np.diag(cm) / cm.sum(1)
    precision = np.diag(cm) / np.where(cm.sum(0) > 0, cm.sum(0), 1)
    both = precision + recall
    f1 = np.where(both > 0, 2 * precision * recall / np.where(both > 0, both, 1), 0)
    assert t["balanced_accuracy"] == pytest.approx(recall.mean())  # mean per-class recall
    assert t["macro_f1"] == pytest.approx(f1.mean())
    assert t["majority_rate"] == pytest.approx(cm.sum(1).max() / cm.sum())
    ckpt = torch.load(tmp_path / "checkpoints" / "best.ckpt", weights_only=True)
    from gearnet.models.persist import load_sklearn

    assert load_sklearn(ckpt["gearnet"]["sklearn"]).get_params()["class_weight"] == "balanced"


@pytest.mark.parametrize("model", ["knn", "anfis"])
def test_class_weight_is_refused_where_unsupported(tmp_path, small_store, model):  # noqa: F811
    cfg = _cfg(tmp_path, [f"model={model}", "model.class_weight=balanced", "data=store", f"data.path={small_store}"])
    with pytest.raises(ValueError, match=r"model.class_weight=.balanced.: .*takes no class weights.*; svm and rf do"):
        run(cfg, tmp_path)


def test_regression_head_threshold_is_six_for_codes_2_and_10():
    out = torch.tensor([[1.0], [5.999], [6.001], [12.0]], dtype=torch.float64)
    np.testing.assert_array_equal(targets.decode(out, "regression", [2.0, 10.0]).numpy(), [0, 0, 1, 1])
