"""Hyperparameter tuning on the training split only (``model.tune=true``).

Every model (ANFIS and the scikit-learn baselines) is tuned the same way: scikit-learn
:class:`~sklearn.model_selection.GridSearchCV` over the model's ``tune_grid`` (configs/model/*.yaml),
scored by ``evaluation.tune_scoring`` (balanced accuracy by default) on an inner
:class:`~sklearn.model_selection.StratifiedGroupKFold` of the **training split** grouped by
``run_id`` (no run in both the inner fit and the inner validation part; classes kept in
proportion as far as whole runs allow).  The test split is never passed in: tuning receives only
``data.X_train``, ``data.y_train`` and ``data.groups_train``.  The winner is refitted on the whole
training split by the caller; the chosen values go to ``metrics.json`` as ``best_params``.

ANFIS is tuned through :class:`gearnet.models.ANFISClassifier` (the same hybrid trainer the
Lightning module runs, with the run's epochs, output encoding and codes); the final ANFIS is then
trained under Lightning with the chosen values, as an untuned run would be.

Scope of "on the training split only": the Fisher ranking and the scaler are fitted on the whole
training split before the inner folds are drawn, so the inner validation folds have seen them
(the same for every model); the outer test split has not.
"""

from __future__ import annotations

import logging
import time
import warnings

import numpy as np
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger("gearnet.train")

#: ANFIS hyperparameters a tune_grid may name -> ANFISClassifier parameter
ANFIS_TUNABLE = {"n_mfs": "n_mfs", "rules": "rules", "n_rules": "n_rules", "ridge": "ridge",
                 "step_rule": "step_rule", "initial_step": "step_size", "lr": "lr"}


def inner_cv(y: np.ndarray, groups: np.ndarray, folds: int, seed: int):
    """The inner splitter and its folds: StratifiedGroupKFold over ``groups`` (run_id)."""
    from sklearn.model_selection import StratifiedGroupKFold

    n_groups = np.unique(groups).size
    if int(folds) < 2:
        raise ValueError(f"evaluation.tune_folds must be >= 2, got {folds!r}")
    if n_groups < 2:
        raise ValueError(f"tuning needs at least 2 runs (groups) in the training split, got {n_groups}")
    n = min(int(folds), n_groups)
    cv = StratifiedGroupKFold(n_splits=n, shuffle=True, random_state=int(seed))
    with warnings.catch_warnings():
        # "The least populated class has only k members": fewer runs than folds in some class
        warnings.simplefilter("ignore", UserWarning)
        return list(cv.split(np.zeros((len(y), 1)), y, groups))


def _grid(cfg: DictConfig):
    grid = cfg.model.get("tune_grid")
    if grid is None:
        raise ValueError(f"model.tune=true but model {cfg.model.name!r} has no tune_grid")
    grid = OmegaConf.to_container(grid, resolve=True)
    grids = grid if isinstance(grid, list) else [grid]
    for g in grids:
        if not isinstance(g, dict) or not g:
            raise ValueError(f"model.tune_grid must be a mapping of parameter -> list of values (or a list of them), got {g!r}")
        for k, v in g.items():
            if not isinstance(v, list) or not v:
                raise ValueError(f"model.tune_grid.{k} must be a non-empty list, got {v!r}")
    return grids


def anfis_estimator(cfg: DictConfig, seed: int):
    """The scikit-learn ANFIS that mirrors the Lightning run of ``cfg`` (for tuning)."""
    from gearnet.models import ANFISClassifier

    m = cfg.model
    codes = cfg.task.get("class_codes")
    return ANFISClassifier(
        n_mfs=OmegaConf.to_container(m.n_mfs) if OmegaConf.is_list(m.n_mfs) else int(m.n_mfs),
        rules=m.rules, n_rules=m.get("n_rules"), epochs=int(cfg.trainer.max_epochs),
        learning=m.learning, output=cfg.task.get("output_mode", "classification"),
        class_codes=OmegaConf.to_container(codes) if codes is not None else None,
        step_rule=m.step_rule, step_size=float(m.initial_step), lr=float(m.lr),
        ridge=None if m.get("ridge") is None else float(m.ridge), batch_size=int(m.batch_size),
        standardize=False, random_state=int(seed),
    )


def tune(cfg: DictConfig, estimator, X_train: np.ndarray, y_train: np.ndarray,
         groups_train: np.ndarray, seed: int) -> dict:
    """Grid search of ``cfg.model.tune_grid`` on the training split; returns the tuning record
    ``{"best_params", "best_cv_score", "scoring", "folds", "candidates", "tune_time_s"}``."""
    from sklearn.model_selection import GridSearchCV

    grids = _grid(cfg)
    if cfg.model.kind == "anfis":
        unknown = sorted({k for g in grids for k in g} - set(ANFIS_TUNABLE))
        if unknown:
            raise ValueError(f"model.tune_grid: {unknown} cannot be tuned for ANFIS; tunable: {sorted(ANFIS_TUNABLE)}")
        grids = [{ANFIS_TUNABLE[k]: v for k, v in g.items()} for g in grids]
    evaluation = cfg.get("evaluation") or {}
    scoring = str(evaluation.get("tune_scoring", "balanced_accuracy"))
    folds = inner_cv(y_train, groups_train, int(evaluation.get("tune_folds", 3)), seed)
    search = GridSearchCV(estimator, grids, scoring=scoring, cv=folds, refit=False, n_jobs=1,
                          error_score=np.nan)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # e.g. y_pred holds a class absent from a fold
        search.fit(X_train, y_train)
    scores = np.asarray(search.cv_results_["mean_test_score"], dtype=float)
    if not np.isfinite(scores).any():
        raise ValueError(f"model.tune_grid: every candidate failed to fit for model {cfg.model.name!r}")
    best = dict(search.best_params_)
    if cfg.model.kind == "anfis":
        back = {v: k for k, v in ANFIS_TUNABLE.items()}
        best = {back[k]: v for k, v in best.items()}
    record = {
        "best_params": {k: (v.item() if isinstance(v, np.generic) else v) for k, v in best.items()},
        "best_cv_score": float(search.best_score_),
        "scoring": scoring,
        "folds": len(folds),
        "candidates": int(scores.size),
        "failed_candidates": int((~np.isfinite(scores)).sum()),
        "tune_time_s": time.perf_counter() - t0,
    }
    log.info("tuned %s: %s (inner CV %s %.4f over %d candidates x %d folds)", cfg.model.name,
             record["best_params"], scoring, record["best_cv_score"], record["candidates"], record["folds"])
    return record


def with_params(cfg: DictConfig, params: dict) -> DictConfig:
    """A copy of ``cfg`` whose ``model`` node holds the tuned ``params`` (ANFIS)."""
    return OmegaConf.merge(cfg, {"model": params})
