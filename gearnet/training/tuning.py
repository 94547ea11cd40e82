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
from collections.abc import Sequence
from typing import Any

import numpy as np

from gearnet.training.model_settings import AnfisSettings, EvaluationSettings, ModelSettings

__all__ = ["ANFIS_TUNABLE", "inner_cv", "grids", "anfis_estimator", "tune"]

log = logging.getLogger("gearnet.train")

#: ANFIS hyperparameters a tune_grid may name -> ANFISClassifier parameter
ANFIS_TUNABLE = {"n_mfs": "n_mfs", "rules": "rules", "n_rules": "n_rules", "ridge": "ridge",
                 "step_rule": "step_rule", "initial_step": "step_size", "lr": "lr"}


def inner_cv(y: np.ndarray, groups: np.ndarray, folds: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """The inner folds of the training split: StratifiedGroupKFold over ``groups`` (run_id).

    Parameters
    ----------
    y : numpy.ndarray
        Training labels [n].
    groups : numpy.ndarray
        The group of each row (run_id) [n].
    folds : int
        Folds wanted (``evaluation.tune_folds``), at most one per group.
    seed : int
        Shuffle seed.

    Returns
    -------
    list of (numpy.ndarray, numpy.ndarray)
        ``(fit_rows, validation_rows)`` per fold.

    Raises
    ------
    ValueError
        ``folds`` below 2, or fewer than 2 groups.
    """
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


def grids(model: ModelSettings) -> list[dict[str, list]]:
    """The grids of ``model.tune_grid`` (validated with the settings) as GridSearchCV takes them.

    Parameters
    ----------
    model : ModelSettings
        The ``model`` group.

    Returns
    -------
    list of dict
        One grid per entry: parameter -> list of values.

    Raises
    ------
    ValueError
        The model has no ``tune_grid``.
    """
    if model.tune_grid is None:
        raise ValueError(f"model.tune=true but model {model.name!r} has no tune_grid")
    return [{k: list(v) for k, v in g.items()} for g in model.tune_grid]


def anfis_estimator(anfis: AnfisSettings, epochs: int, output_mode: str, class_codes: Sequence | None,
                    seed: int) -> Any:
    """The scikit-learn ANFIS that mirrors the Lightning run of these settings (for tuning).

    Parameters
    ----------
    anfis : AnfisSettings
        The hyper-parameters.
    epochs : int
        Training epochs (``trainer.max_epochs``) [epochs].
    output_mode : str
        ``classification`` or ``regression`` (``task.output_mode``).
    class_codes : sequence or None
        Codes per class of ``output_mode=regression``.
    seed : int
        The repeat's seed.

    Returns
    -------
    gearnet.models.ANFISClassifier
        Unfitted, on standardised inputs as given (``standardize=False``).
    """
    from gearnet.models import ANFISClassifier

    return ANFISClassifier(
        n_mfs=anfis.n_mfs if isinstance(anfis.n_mfs, int) else list(anfis.n_mfs),
        rules=anfis.rules, n_rules=anfis.n_rules, epochs=int(epochs),
        learning=anfis.learning, output=output_mode,
        class_codes=None if class_codes is None else list(class_codes),
        step_rule=anfis.step_rule, step_size=anfis.initial_step, lr=anfis.lr,
        ridge=anfis.ridge, batch_size=anfis.batch_size,
        standardize=False, random_state=int(seed),
    )


def tune(model: ModelSettings, evaluation: EvaluationSettings, estimator, X_train: np.ndarray,
         y_train: np.ndarray, groups_train: np.ndarray, seed: int) -> dict:
    """Grid search of ``model.tune_grid`` on the training split only.

    Parameters
    ----------
    model : ModelSettings
        The ``model`` group (its grid; ANFIS's names are mapped to ANFISClassifier's).
    evaluation : EvaluationSettings
        The inner folds and the scorer (``evaluation.tune_folds``, ``evaluation.tune_scoring``).
    estimator : sklearn estimator
        The model to tune (:func:`anfis_estimator` for ANFIS).
    X_train, y_train, groups_train : numpy.ndarray
        The training split's features [n, k], labels [n] and runs [n].
    seed : int
        The repeat's seed (the inner folds).

    Returns
    -------
    dict
        ``{"best_params", "best_cv_score", "scoring", "folds", "candidates", "failed_candidates",
        "tune_time_s"}`` (``best_params`` by the ``model`` keys; ``tune_time_s`` in s).

    Raises
    ------
    ValueError
        A grid naming what ANFIS cannot tune, too few runs for the folds, every candidate failed.
    """
    from sklearn.model_selection import GridSearchCV

    candidates = grids(model)
    if model.kind == "anfis":
        unknown = sorted({k for g in candidates for k in g} - set(ANFIS_TUNABLE))
        if unknown:
            raise ValueError(f"model.tune_grid: {unknown} cannot be tuned for ANFIS; "
                             f"tunable: {sorted(ANFIS_TUNABLE)}")
        candidates = [{ANFIS_TUNABLE[k]: v for k, v in g.items()} for g in candidates]
    scoring = evaluation.tune_scoring
    folds = inner_cv(y_train, groups_train, evaluation.tune_folds, seed)
    search = GridSearchCV(estimator, candidates, scoring=scoring, cv=folds, refit=False, n_jobs=1,
                          error_score=np.nan)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # e.g. y_pred holds a class absent from a fold
        search.fit(X_train, y_train)
    scores = np.asarray(search.cv_results_["mean_test_score"], dtype=float)
    if not np.isfinite(scores).any():
        raise ValueError(f"model.tune_grid: every candidate failed to fit for model {model.name!r}")
    best = dict(search.best_params_)
    if model.kind == "anfis":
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
    log.info("tuned %s: %s (inner CV %s %.4f over %d candidates x %d folds)", model.name,
             record["best_params"], scoring, record["best_cv_score"], record["candidates"], record["folds"])
    return record
