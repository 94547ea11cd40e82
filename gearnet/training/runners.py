"""The model kinds of an experiment, one :class:`Runner` each, and the settings they read.

:class:`ExperimentSettings` bundles what an experiment reads of its config, each group validated
once (the data side's :class:`~gearnet.training.prepare.PrepareSettings`, the model side's
:class:`~gearnet.training.model_settings.ModelSettings`, :class:`TrainerSettings`,
:class:`EvaluationSettings`).  :data:`RUNNERS` maps ``model.kind`` to its :class:`Runner`: how it
is fitted (tuned first with ``model.tune``), whether it takes class weights, learns its features
or records ANFIS's output mode, and its hyper-parameters for TensorBoard.  Adding a model kind is
one entry here and one settings class in :data:`gearnet.training.model_settings.MODEL_PARAMS`.
"""

from __future__ import annotations

import pathlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gearnet.training.data import PreparedData
from gearnet.training.model_settings import (
    MODEL_PARAMS,
    AnfisSettings,
    EvaluationSettings,
    FitResult,
    ModelSettings,
    SignalSettings,
    TrainerSettings,
)
from gearnet.training.prepare import PrepareSettings
from gearnet.utils.targets import build_from_target

__all__ = ["ExperimentSettings", "Runner", "RUNNERS", "MODEL_KINDS", "runner_of", "fit_model", "make_estimator",
           "fit_sklearn"]


@dataclass(frozen=True)
class ExperimentSettings:
    """Everything an experiment reads of its config, validated once
    (:func:`gearnet.training.experiment.experiment_settings` builds it from a composed config;
    a caller without Hydra builds each part with its ``from_mapping``).

    Parameters
    ----------
    prepare : PrepareSettings
        The data side: ``data``, ``physics``, ``features``, ``task`` and ``seed``.
    model : ModelSettings
        The ``model`` group.
    trainer : TrainerSettings
        The ``trainer`` group.
    evaluation : EvaluationSettings
        The ``evaluation`` group.
    tensorboard : dict or None
        The keyword arguments of the TensorBoard logger (``logger.tensorboard``; its ``save_dir``
        is the run folder); None: no logger.
    """

    prepare: PrepareSettings
    model: ModelSettings
    trainer: TrainerSettings = field(default_factory=TrainerSettings)
    evaluation: EvaluationSettings = field(default_factory=EvaluationSettings)
    tensorboard: dict[str, Any] | None = None

    @property
    def seed(self) -> int:
        """The config's seed (repeat 0's split and model)."""
        return self.prepare.seed


def _no_check(settings: ExperimentSettings) -> None:
    return None


def _check_anfis(settings: ExperimentSettings) -> None:
    mode = settings.prepare.task.output_mode
    if mode not in ("classification", "regression"):
        raise ValueError(f"task.output_mode {mode!r}; valid: ['classification', 'regression']")


def _fit_anfis(settings: ExperimentSettings, data: PreparedData, out: pathlib.Path, logger) -> FitResult:
    from gearnet.training import tuning
    from gearnet.training.anfis_runner import fit_anfis
    from gearnet.training.log_noise import quiet_lightning

    model, task = settings.model, settings.prepare.task
    record = None
    if model.tune:
        estimator = tuning.anfis_estimator(model.params, settings.trainer.max_epochs, task.output_mode,
                                           task.class_codes, data.seed)
        record = tuning.tune(model, settings.evaluation, estimator, data.X_train, data.y_train,
                             data.groups_train, data.seed)
        model = model.tuned(record["best_params"])
    with quiet_lightning():  # Lightning's advert and two notices that are not the user's business
        return _with_tuning(fit_anfis(model.params, settings.trainer, task.output_mode, task.class_codes,
                                      data, out, logger), record)


def _fit_sklearn(settings: ExperimentSettings, data: PreparedData, out: pathlib.Path, logger) -> FitResult:
    from gearnet.training import tuning

    record = None
    estimator = make_estimator(settings.model, data.seed)
    if settings.model.tune:
        record = tuning.tune(settings.model, settings.evaluation, estimator, data.X_train, data.y_train,
                             data.groups_train, data.seed)
        estimator.set_params(**record["best_params"])
    return _with_tuning(fit_sklearn(estimator, data), record)


def _fit_signal(settings: ExperimentSettings, data: PreparedData, out: pathlib.Path, logger) -> FitResult:
    from gearnet.training.deep.runner import fit_signal
    from gearnet.training.log_noise import quiet_lightning

    with quiet_lightning():  # cnn_anfis, cnn: windows in, tuned inside (docs/deep.md)
        return fit_signal(settings.model, settings.trainer, settings.evaluation, settings.prepare.features,
                          settings.prepare.data.shaft_hz, data, out, logger)


def _with_tuning(result: FitResult, record: dict | None) -> FitResult:
    if record is not None:
        result.extra["best_params"] = record["best_params"]
        result.extra["tuning"] = {k: v for k, v in record.items() if k != "best_params"}
    return result


def _anfis_hparams(settings: ExperimentSettings) -> dict[str, Any]:
    p: AnfisSettings = settings.model.params
    n_mfs = p.n_mfs if isinstance(p.n_mfs, int) else str(p.n_mfs)
    return {"n_mfs": n_mfs, "rules": p.rules, "learning": p.learning, "epochs": settings.trainer.max_epochs}


def _signal_hparams(settings: ExperimentSettings) -> dict[str, Any]:
    p: SignalSettings = settings.model.params
    return {"input": p.input, "lr": p.lr, "hybrid": p.hybrid, "epochs": settings.trainer.max_epochs}


@dataclass(frozen=True)
class Runner:
    """What the experiment needs of one model kind (``model.kind``).

    Parameters
    ----------
    kind : str
        The ``model.kind`` it runs.
    fit : callable
        ``fit(settings, data, out, logger) -> FitResult``: tuned (``model.tune``) and fitted on one
        repeat's data (:class:`ExperimentSettings`, :class:`~gearnet.training.data.PreparedData`,
        the repeat's folder, repeat 0's logger or None), predictions on its test split.
    learns_features : bool
        The model learns its features from the windows (no Fisher selection is reported; the
        inputs are z-scored windows).
    class_weights : bool
        The model may take ``model.class_weight``.
    anfis_output : bool
        The model's checkpoint records ``task.output_mode`` (ANFIS); the others classify.
    check : callable
        ``check(settings)``: the kind's own setting checks (raise ValueError naming the key).
    hparams : callable or None
        ``hparams(settings) -> dict``: the kind's hyper-parameters for TensorBoard.
    """

    kind: str
    fit: Callable[[ExperimentSettings, PreparedData, pathlib.Path, Any], FitResult]
    learns_features: bool = False
    class_weights: bool = True
    anfis_output: bool = False
    check: Callable[[ExperimentSettings], None] = _no_check
    hparams: Callable[[ExperimentSettings], dict] | None = field(default=None)


#: the model kinds, one runner each (their settings: ``model_settings.MODEL_PARAMS``, the same keys)
RUNNERS: dict[str, Runner] = {r.kind: r for r in (
    Runner("anfis", _fit_anfis, class_weights=False, anfis_output=True, check=_check_anfis, hparams=_anfis_hparams),
    Runner("sklearn", _fit_sklearn),
    Runner("signal", _fit_signal, learns_features=True, class_weights=False, hparams=_signal_hparams),
)}
MODEL_KINDS = tuple(RUNNERS)
assert set(MODEL_KINDS) == set(MODEL_PARAMS), "every model kind has a runner and a settings class"


def runner_of(model: ModelSettings) -> Runner:
    """The :class:`Runner` of ``model.kind``.

    Parameters
    ----------
    model : ModelSettings
        The ``model`` group (its kind validated).

    Returns
    -------
    Runner
    """
    return RUNNERS[model.kind]


def fit_model(settings: ExperimentSettings, data: PreparedData, out: pathlib.Path, logger) -> FitResult:
    """Fit the configured model on one repeat's data (through its :class:`Runner`), after tuning
    it on the training split when ``model.tune`` is true.

    Parameters
    ----------
    settings : ExperimentSettings
        The run's settings.
    data : PreparedData
        One repeat's data.
    out : pathlib.Path
        The repeat's folder (checkpoints).
    logger : TensorBoardLogger or None
        Repeat 0's logger.

    Returns
    -------
    FitResult
    """
    return runner_of(settings.model).fit(settings, data, out, logger)


def make_estimator(model: ModelSettings, seed: int):
    """The scikit-learn estimator of ``model`` (``model.kind=sklearn``) with this repeat's seed.

    Parameters
    ----------
    model : ModelSettings
        The ``model`` group; its ``params.estimator`` is the ``_target_`` mapping.
    seed : int
        The repeat's seed (``random_state`` where the estimator takes one).

    Returns
    -------
    sklearn estimator
        Unfitted, with ``model.class_weight`` set.

    Raises
    ------
    ValueError
        Class weights for an estimator that takes none; an estimator that cannot be built.
    """
    estimator = build_from_target(model.params.estimator, "model.estimator")
    params = estimator.get_params()
    if "random_state" in params:
        estimator.set_params(random_state=int(seed))
    class_weight = model.class_weight
    if class_weight is not None:
        if "class_weight" not in params:
            raise ValueError(f"model.class_weight={class_weight!r}: model {model.name!r} "
                             f"({type(estimator).__name__}) takes no class weights; svm and rf do")
        estimator.set_params(class_weight=class_weight)
    return estimator


def fit_sklearn(estimator, data: PreparedData) -> FitResult:
    """Fit a scikit-learn baseline on exactly the selected, scaled training features.

    Parameters
    ----------
    estimator : sklearn estimator
        Unfitted (:func:`make_estimator`, tuned parameters set).
    data : PreparedData
        The repeat's data.

    Returns
    -------
    FitResult
        Test predictions, training time [s], the estimator (``estimator_object``) and its repr.
    """
    t0 = time.perf_counter()
    estimator.fit(data.X_train, data.y_train)
    train_time = time.perf_counter() - t0
    return FitResult(y_pred=np.asarray(estimator.predict(data.X_test)), train_time_s=train_time,
                     extra={"estimator": repr(estimator), "estimator_object": estimator})
