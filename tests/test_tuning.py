"""model.tune=true: inner grouped CV on the training split only (leak marker), best_params saved."""

from __future__ import annotations

import json

import numpy as np
import pytest
from omegaconf import open_dict
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.neighbors import KNeighborsClassifier
from test_evaluation import small_store  # noqa: F401  (fixture)
from test_train import _cfg

from gearnet.training import experiment
from gearnet.training.experiment import run
from gearnet.training.tuning import inner_cv

MARKER = 1.0e6  # no standardised feature comes near this
CALLS: list[tuple[str, np.ndarray]] = []


class RecordingClassifier(ClassifierMixin, BaseEstimator):
    """k-NN that records the inputs of every fit and predict call."""

    def __init__(self, n_neighbors=3):
        self.n_neighbors = n_neighbors

    def fit(self, X, y):
        CALLS.append(("fit", np.array(X)))
        self.knn_ = KNeighborsClassifier(self.n_neighbors).fit(X, y)
        self.classes_ = self.knn_.classes_
        return self

    def predict(self, X):
        CALLS.append(("predict", np.array(X)))
        return self.knn_.predict(X)


def test_tuning_never_sees_the_test_split(tmp_path, small_store, monkeypatch):  # noqa: F811
    real_prepare = experiment.prepare_data

    def prepare_with_marker(*args, **kwargs):
        data = real_prepare(*args, **kwargs)
        data.X_test[:] = MARKER  # every test row carries the marker
        return data

    monkeypatch.setattr(experiment, "prepare_data", prepare_with_marker)
    CALLS.clear()
    cfg = _cfg(tmp_path, ["model=knn", "model.tune=true", "data=store", f"data.path={small_store}",
                          "evaluation.tune_folds=3"])
    with open_dict(cfg):
        cfg.model.estimator = {"_target_": f"{__name__}.RecordingClassifier", "n_neighbors": 3}
        cfg.model.tune_grid = {"n_neighbors": [1, 3, 5]}
    metrics = run(cfg, tmp_path)
    fits = [X for kind, X in CALLS if kind == "fit"]
    predicts = [X for kind, X in CALLS if kind == "predict"]
    assert len(fits) == 3 * 3 + 1  # 3 candidates x 3 inner folds, then the refit on the training split
    assert not any((X == MARKER).any() for X in fits)
    marked = [X for X in predicts if (X == MARKER).any()]
    assert len(marked) == 1 and (marked[0] == MARKER).all()  # only the final test evaluation
    assert predicts[-1] is marked[0] or (predicts[-1] == MARKER).all()
    assert metrics["best_params"]["n_neighbors"] in (1, 3, 5)
    assert metrics["tuning"]["folds"] == 3 and metrics["tuning"]["candidates"] == 3


def test_inner_folds_are_grouped_by_run():
    y = np.repeat([0, 1, 2], 30)
    groups = np.repeat(np.arange(18), 5)
    folds = inner_cv(y, groups, 3, seed=0)
    assert len(folds) == 3
    for fit_idx, val_idx in folds:
        assert not set(groups[fit_idx]) & set(groups[val_idx])
        assert set(np.unique(y[val_idx])) == {0, 1, 2}
    with pytest.raises(ValueError, match="tune_folds must be >= 2"):
        inner_cv(y, groups, 1, seed=0)


@pytest.mark.parametrize("model", ["svm", "anfis"])
def test_tuned_run_with_repeats_writes_best_params_and_ci(tmp_path, small_store, model):  # noqa: F811
    extra = ["model.tune_grid={C:[1.0,100.0],gamma:[0.1,1.0]}"] if model == "svm" else [
        "trainer.max_epochs=3", "model.tune_grid=[{rules:[grid],n_mfs:[2],ridge:[0.001,0.1]}]"]
    cfg = _cfg(tmp_path, [f"model={model}", "model.tune=true", "evaluation.repeats=3", "data=store",
                          f"data.path={small_store}", *extra])
    run(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    lo, hi = saved["summary"]["accuracy_ci95"]
    assert lo <= saved["summary"]["accuracy_mean"] <= hi
    if model == "svm":
        grid = {"C": [1.0, 100.0], "gamma": [0.1, 1.0]}
    else:
        grid = {"n_mfs": [2], "ridge": [0.001, 0.1], "rules": ["grid"]}
    for rep in [saved, *saved["repeats"]]:
        assert set(rep["best_params"]) == set(grid)
        assert all(rep["best_params"][k] in v for k, v in grid.items())


def test_report_lists_the_most_chosen_params(tmp_path, small_store):  # noqa: F811
    from collections import Counter

    from gearnet.training.reports.sweep import write_report

    cfg = _cfg(tmp_path / "run", ["model=knn", "model.tune=true", "evaluation.repeats=3", "data=store",
                                  f"data.path={small_store}", "model.tune_grid={n_neighbors:[1,5],weights:[uniform]}"])
    run(cfg, tmp_path / "run")
    reps = json.loads((tmp_path / "run" / "metrics.json").read_text())["repeats"]
    (k, n), = Counter(r["best_params"]["n_neighbors"] for r in reps).most_common(1)
    md = write_report(tmp_path)["markdown"]
    assert f"n_neighbors={k}, weights=uniform ({n}/3)" in md
