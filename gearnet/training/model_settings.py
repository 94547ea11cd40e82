"""Typed settings of an experiment's model side, validated once from plain config mappings.

:func:`gearnet.training.experiment.experiment_settings` builds them at the top of
:func:`gearnet.training.experiment.run`, next to the data side's
:class:`~gearnet.training.prepare.PrepareSettings`; everything below takes these objects or plain
arguments:

* :class:`ModelSettings` - the ``model`` group: ``kind``, ``name``, tuning (``tune``,
  ``tune_grid``), ``class_weight`` and the kind's own hyper-parameters in ``params``
  (:class:`AnfisSettings`, :class:`SklearnSettings` or :class:`SignalSettings`, one class per
  kind in :data:`MODEL_PARAMS`);
* :class:`TrainerSettings` - the ``trainer`` group (Lightning's ``Trainer`` and the torch threads);
* :class:`EvaluationSettings` - the ``evaluation`` group (repeats, interval level, inner folds).

Hydra passes command-line values through as given (``model.n_mfs=abc`` arrives as the string
``"abc"``), so each ``from_mapping`` raises one :class:`ValueError` naming the key, the value and
what was expected (``model.n_mfs='abc': expected an integer >= 1 ...``) instead of ``int()``'s
message deep in the training.  Checks that need the data (``model.input_revolutions`` against the
windows, ``features.k`` against the candidates) stay where the data is known.

:class:`FitResult` is what fitting one model on one split hands back to the experiment (it lives
here, below both the experiment that evaluates it and the runners that produce it).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from gearnet.utils.inputs import shown

__all__ = ["AnfisSettings", "SklearnSettings", "SignalSettings", "MODEL_PARAMS", "ModelSettings",
           "TrainerSettings", "EvaluationSettings", "FitResult"]


def _fail(key: str, value: Any, expected: str) -> ValueError:
    return ValueError(f"{key}={shown(value)}: expected {expected}")


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))


def _integer(key: str, value: Any, default: int | None, lo: int = 1) -> int | None:
    """``value`` (``default`` where it is None) as an integer >= ``lo``."""
    if value is None:
        return default
    if not (_is_int(value) and value >= lo):
        raise _fail(key, value, f"an integer >= {lo}")
    return int(value)


def _positive(key: str, value: Any, default: float | None = None) -> float:
    """``value`` (``default`` where it is None and a default is given) as a number > 0."""
    if value is None and default is not None:
        return default
    if not (_is_number(value) and value > 0):
        raise _fail(key, value, "a number > 0")
    return float(value)


def _n_mfs(key: str, value: Any, what: str) -> int | list[int]:
    if _is_int(value) and value >= 1:
        return int(value)
    if isinstance(value, (list, tuple)) and value and all(_is_int(m) and m >= 1 for m in value):
        return [int(m) for m in value]
    raise _fail(key, value, f"an integer >= 1 (MFs per {what}) or a list of them")


def _ridge(key: str, value: Any, default: str) -> float | None:
    if value is None:
        return None
    if not (_is_number(value) and value >= 0):
        raise _fail(key, value, f"a number >= 0 or null ({default})")
    return float(value)


@dataclass(frozen=True)
class AnfisSettings:
    """The hyper-parameters of ``model.kind=anfis`` (configs/model/anfis.yaml).

    Parameters
    ----------
    n_mfs : int or list of int
        Gaussian membership functions per input (one count, or one per input).
    rules : str
        The rule base: ``grid`` (every combination of MFs), ``cluster`` (one rule per k-means
        cluster) or ``auto``.
    n_rules : int or None
        Rules of ``rules=cluster`` (None: the estimator's default).
    learning : str
        ``hybrid`` (least-squares consequents, gradient premises) or ``gradient``.
    step_rule : str
        ``matlab`` (Jang's step-size rule) or ``adam``.
    initial_step : float
        The step rule's initial step [-].
    lr : float
        Adam's learning rate (``step_rule=adam``, ``learning=gradient``) [-].
    ridge : float or None
        Relative ridge of the least-squares step [-] (None: the classifier's default).
    batch_size : int
        Mini-batch size of ``learning=gradient`` [windows] (hybrid learning is full-batch).
    """

    n_mfs: int | list[int] = 2
    rules: str = "grid"
    n_rules: int | None = None
    learning: str = "hybrid"
    step_rule: str = "matlab"
    initial_step: float = 0.01
    lr: float = 0.01
    ridge: float | None = 1e-2
    batch_size: int = 64

    @classmethod
    def from_mapping(cls, model: Mapping[str, Any]) -> AnfisSettings:
        """Validate the ANFIS keys of the plain ``model`` group.

        Parameters
        ----------
        model : mapping
            The resolved ``model`` group.

        Returns
        -------
        AnfisSettings

        Raises
        ------
        ValueError
            A setting of the wrong type or out of range, naming the key (``model.n_mfs``).
        """
        m = dict(model)
        d = cls()
        return cls(n_mfs=_n_mfs("model.n_mfs", m.get("n_mfs"), "input"), rules=str(m.get("rules", d.rules)),
                   n_rules=_integer("model.n_rules", m.get("n_rules"), None),
                   learning=str(m.get("learning", d.learning)), step_rule=str(m.get("step_rule", d.step_rule)),
                   initial_step=_positive("model.initial_step", m.get("initial_step"), d.initial_step),
                   lr=_positive("model.lr", m.get("lr"), d.lr),
                   ridge=_ridge("model.ridge", m.get("ridge"), "the classifier default"),
                   batch_size=_integer("model.batch_size", m.get("batch_size"), d.batch_size))


@dataclass(frozen=True)
class SklearnSettings:
    """The estimator of ``model.kind=sklearn`` (configs/model/svm.yaml, knn.yaml, rf.yaml).

    Parameters
    ----------
    estimator : dict
        The estimator as a ``_target_`` mapping: the class's import path under ``_target_``, its
        constructor's arguments beside it (:func:`gearnet.utils.targets.build_from_target`).
    """

    estimator: dict[str, Any]

    @classmethod
    def from_mapping(cls, model: Mapping[str, Any]) -> SklearnSettings:
        """Validate ``model.estimator`` of the plain ``model`` group.

        Parameters
        ----------
        model : mapping
            The resolved ``model`` group.

        Returns
        -------
        SklearnSettings

        Raises
        ------
        ValueError
            ``model.estimator`` is no mapping with a ``_target_``.
        """
        est = model.get("estimator")
        if not (isinstance(est, Mapping) and isinstance(est.get("_target_"), str)):
            raise _fail("model.estimator", est, "a mapping with a _target_ (e.g. sklearn.svm.SVC) and its arguments")
        return cls(estimator=dict(est))


@dataclass(frozen=True)
class SignalSettings:
    """The hyper-parameters of ``model.kind=signal``: ``model=cnn_anfis`` and ``model=cnn``
    (configs/model/cnn_anfis.yaml, cnn.yaml; docs/deep.md).

    Parameters
    ----------
    input : str
        What the network sees of a window: ``raw``, ``angle`` or ``residual``.
    input_revolutions : int or None
        Whole revolutions of ``angle`` / ``residual`` inputs (None: as many as every window holds;
        checked against the windows where they are known).
    lr : float
        Adam's learning rate [-].
    weight_decay : float
        Adam's weight decay [-].
    batch_size : int
        Mini-batch size [windows].
    hybrid : bool
        Jang's least-squares step for the ANFIS head's consequents (``cnn_anfis`` only).
    ridge : float or None
        Relative ridge of that step [-] (None: 0.1).
    n_features : int
        Learned features, the ANFIS head's inputs (``cnn_anfis``).
    n_mfs : int or list of int
        Gaussian MFs per learned feature (``cnn_anfis``).
    rules : str
        The head's rule base, ``grid`` or ``cluster`` (``cnn_anfis``).
    n_rules : int or None
        Rules of ``rules=cluster`` (``cnn_anfis``).
    hidden : int
        Units of the fully connected layer (``cnn``).
    dropout : float
        Dropout before the classifier (``cnn``) [-], in [0, 1).
    """

    input: str = "raw"
    input_revolutions: Any = None
    lr: float = 1e-3
    weight_decay: float = 0.0
    batch_size: int = 64
    hybrid: bool = False
    ridge: float | None = None
    n_features: int = 4
    n_mfs: int | list[int] = 2
    rules: str = "grid"
    n_rules: int | None = None
    hidden: int = 100
    dropout: float = 0.0

    @classmethod
    def from_mapping(cls, model: Mapping[str, Any]) -> SignalSettings:
        """Validate the signal models' keys of the plain ``model`` group.

        Parameters
        ----------
        model : mapping
            The resolved ``model`` group (its ``name`` says ``cnn_anfis`` or ``cnn``).

        Returns
        -------
        SignalSettings

        Raises
        ------
        ValueError
            A setting of the wrong type or out of range, naming the key (``model.input``).
        """
        from gearnet.features.signal_inputs import INPUT_KINDS

        m = dict(model)
        d = cls()
        kind = m.get("input")
        if kind not in INPUT_KINDS:
            raise _fail("model.input", kind, f"one of {list(INPUT_KINDS)}")
        lr = _positive("model.lr", m.get("lr"))
        nonneg = {}
        for key in ("weight_decay", "dropout"):
            v = m.get(key)
            if v is not None and not (_is_number(v) and v >= 0):
                raise _fail(f"model.{key}", v, "a number >= 0")
            nonneg[key] = getattr(d, key) if v is None else float(v)
        if not nonneg["dropout"] < 1:
            raise _fail("model.dropout", m.get("dropout"), "a number in [0, 1)")
        ints = {key: _integer(f"model.{key}", m.get(key), getattr(d, key))
                for key in ("batch_size", "n_features", "hidden")}
        hybrid = m.get("hybrid")
        if hybrid is not None and not isinstance(hybrid, bool):
            raise _fail("model.hybrid", hybrid, "true or false")
        cnn_anfis = m.get("name") == "cnn_anfis"
        if hybrid and not cnn_anfis:
            raise _fail("model.hybrid", hybrid, "false: the least-squares step needs the ANFIS head of model=cnn_anfis")
        n_mfs = _n_mfs("model.n_mfs", m.get("n_mfs"), "learned feature") if cnn_anfis else d.n_mfs
        ridge = _ridge("model.ridge", m.get("ridge"), "0.1") if cnn_anfis else None
        return cls(input=str(kind), input_revolutions=m.get("input_revolutions"), lr=lr, hybrid=bool(hybrid),
                   ridge=ridge, n_mfs=n_mfs, rules=str(m.get("rules", d.rules)),
                   n_rules=_integer("model.n_rules", m.get("n_rules"), None), **nonneg, **ints)


#: ``model.kind`` -> the class of its hyper-parameters (``ModelSettings.params``)
MODEL_PARAMS: dict[str, type] = {"anfis": AnfisSettings, "sklearn": SklearnSettings, "signal": SignalSettings}


def _grids(name: Any, grid: Any, tune: bool) -> tuple[dict[str, list], ...] | None:
    if grid is None:
        if tune:
            raise ValueError(f"model.tune=true but model {name!r} has no tune_grid")
        return None
    grids = grid if isinstance(grid, (list, tuple)) else [grid]
    for g in grids:
        if not isinstance(g, Mapping) or not g:
            raise ValueError(f"model.tune_grid must be a mapping of parameter -> list of values (or a list of them), "
                             f"got {g!r}")
        for k, v in g.items():
            if not isinstance(v, (list, tuple)) or not v:
                raise ValueError(f"model.tune_grid.{k} must be a non-empty list, got {v!r}")
    return tuple({str(k): list(v) for k, v in g.items()} for g in grids)


@dataclass(frozen=True)
class ModelSettings:
    """The ``model`` group: which model, how it is tuned and its hyper-parameters.

    Parameters
    ----------
    kind : str
        ``anfis``, ``sklearn`` or ``signal`` (the keys of :data:`MODEL_PARAMS`).
    name : str
        The model option (``anfis``, ``svm``, ``knn``, ``rf``, ``cnn_anfis``, ``cnn``): labels the run.
    params : AnfisSettings, SklearnSettings or SignalSettings
        The kind's hyper-parameters.
    tune : bool
        Grid-search ``tune_grid`` on the training split before the fit.
    tune_grid : tuple of dict or None
        The grids: parameter -> list of values.
    class_weight : str, dict or None
        ``balanced``, weights per class, or None (the baselines that take it: svm, rf).
    group : dict
        The plain ``model`` group it was built from (:meth:`tuned` merges into it).
    """

    kind: str
    name: str
    params: AnfisSettings | SklearnSettings | SignalSettings
    tune: bool = False
    tune_grid: tuple[dict[str, list], ...] | None = None
    class_weight: Any = None
    group: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_mapping(cls, model: Mapping[str, Any], options: Mapping[str, str] | None = None) -> ModelSettings:
        """Validate the plain ``model`` group.

        Parameters
        ----------
        model : mapping
            The resolved ``model`` group.
        options : mapping or None
            The model options, name -> kind (``configs/model/*.yaml``): ``model.name`` must be one
            of ``model.kind``'s; None: not checked.

        Returns
        -------
        ModelSettings

        Raises
        ------
        ValueError
            ``model.kind`` unknown, ``model.name`` not an option of that kind, or a setting of the
            wrong type or out of range, naming the key.
        """
        m = dict(model)
        kind = m.get("kind")
        if kind not in MODEL_PARAMS:
            raise ValueError(f"model.kind {kind!r} is not supported; valid: {list(MODEL_PARAMS)}")
        name = m.get("name")
        if options is not None and options.get(name) != kind:
            valid = sorted(n for n, k in options.items() if k == kind)
            raise ValueError(f"model.name {name!r} is not a model option of kind {kind!r}; valid: {valid} "
                             f"(switch models with model=NAME, e.g. model=svm)")
        tune = m.get("tune", False)
        if not isinstance(tune, bool):
            raise _fail("model.tune", tune, "true or false")
        return cls(kind=str(kind), name=str(name), params=MODEL_PARAMS[kind].from_mapping(m), tune=tune,
                   tune_grid=_grids(name, m.get("tune_grid"), tune), class_weight=m.get("class_weight"), group=m)

    def tuned(self, params: Mapping[str, Any]) -> ModelSettings:
        """These settings with the tuned ``params`` in place of the configured values.

        Parameters
        ----------
        params : mapping
            Hyper-parameters by their ``model`` key (``n_mfs``, ``lr``, ...): a tuning's best.

        Returns
        -------
        ModelSettings
            Validated again; ``tune`` and the grid are kept.

        Raises
        ------
        ValueError
            A tuned value of the wrong type or out of range, naming the key.
        """
        return dataclasses.replace(self, params=MODEL_PARAMS[self.kind].from_mapping({**self.group, **params}),
                                   group={**self.group, **params})


@dataclass(frozen=True)
class TrainerSettings:
    """The ``trainer`` group (configs/trainer/*.yaml): Lightning's ``Trainer`` and the threads.

    Parameters
    ----------
    max_epochs : int
        Training epochs (ANFIS, the signal models) [epochs].
    accelerator : str
        Lightning's accelerator (``cpu``, ``gpu``, ``auto``).
    devices : int, str or list
        Lightning's devices, as given.
    strategy : str
        ``auto`` (one process) or ``ddp``: the signal models' fit data-parallel on ``devices``
        processes (started for the fit; gloo on CPU, nccl on GPUs; docs/cluster.md).
    deterministic : bool
        Deterministic algorithms only.
    enable_progress_bar : bool, str or None
        ``true`` / ``false``; None or ``auto``: on only when stdout is a terminal.
    enable_model_summary : bool
        Lightning's model summary.
    log_every_n_steps : int
        Lightning's logging interval [steps].
    num_threads : int
        ``torch.set_num_threads`` for the run [threads].
    """

    max_epochs: int = 200
    accelerator: str = "cpu"
    devices: Any = 1
    strategy: str = "auto"
    deterministic: bool = True
    enable_progress_bar: bool | str | None = None
    enable_model_summary: bool = False
    log_every_n_steps: int = 1
    num_threads: int = 1

    @classmethod
    def from_mapping(cls, trainer: Mapping[str, Any]) -> TrainerSettings:
        """Validate the plain ``trainer`` group.

        Parameters
        ----------
        trainer : mapping
            The resolved ``trainer`` group.

        Returns
        -------
        TrainerSettings

        Raises
        ------
        ValueError
            A setting of the wrong type or out of range, naming the key (``trainer.max_epochs``).
        """
        t = dict(trainer)
        d = cls()
        bar = t.get("enable_progress_bar")
        if not (bar is None or isinstance(bar, bool) or (isinstance(bar, str) and bar.lower() == "auto")):
            raise ValueError(f"trainer.enable_progress_bar={bar!r}: expected true, false or null "
                             f"(auto: on for a terminal)")
        strategy = str(t.get("strategy", d.strategy))
        if strategy not in ("auto", "ddp"):
            raise ValueError(f"trainer.strategy={strategy!r}: expected auto (one process) or ddp (data-parallel "
                             f"on trainer.devices processes)")
        return cls(max_epochs=_integer("trainer.max_epochs", t.get("max_epochs"), d.max_epochs),
                   accelerator=str(t.get("accelerator", d.accelerator)), devices=t.get("devices", d.devices),
                   strategy=strategy,
                   deterministic=bool(t.get("deterministic", d.deterministic)), enable_progress_bar=bar,
                   enable_model_summary=bool(t.get("enable_model_summary", d.enable_model_summary)),
                   log_every_n_steps=_integer("trainer.log_every_n_steps", t.get("log_every_n_steps"),
                                              d.log_every_n_steps),
                   num_threads=_integer("trainer.num_threads", t.get("num_threads"), d.num_threads))


@dataclass(frozen=True)
class EvaluationSettings:
    """The ``evaluation`` group (configs/evaluation/default.yaml; docs/evaluation.md).

    Parameters
    ----------
    repeats : int
        Outer repeats: splits drawn with seeds ``seed, seed + 1, ...`` [-].
    ci_level : float
        Level of the Student-t interval over repeats [-], in (0, 1).
    tune_folds : int
        Inner grouped folds of ``model.tune=true`` [-], >= 2.
    tune_scoring : str
        The scikit-learn scorer the inner cross-validation maximises.
    """

    repeats: int = 1
    ci_level: float = 0.95
    tune_folds: int = 3
    tune_scoring: str = "balanced_accuracy"

    @classmethod
    def from_mapping(cls, evaluation: Mapping[str, Any] | None) -> EvaluationSettings:
        """Validate the plain ``evaluation`` group.

        Parameters
        ----------
        evaluation : mapping or None
            The resolved ``evaluation`` group (None: the defaults).

        Returns
        -------
        EvaluationSettings

        Raises
        ------
        ValueError
            A setting of the wrong type or out of range, naming the key (``evaluation.repeats``).
        """
        e = dict(evaluation or {})
        repeats = e.get("repeats", 1)
        if not (_is_int(repeats) and repeats >= 1):
            raise ValueError(f"evaluation.repeats must be an integer >= 1, got {repeats!r}")
        folds = e.get("tune_folds", 3)
        if not (_is_int(folds) and folds >= 2):
            raise ValueError(f"evaluation.tune_folds must be >= 2, got {folds!r}")
        level = e.get("ci_level", 0.95)
        if not (_is_number(level) and 0 < level < 1):
            raise _fail("evaluation.ci_level", level, "a number in (0, 1), e.g. 0.95")
        return cls(repeats=int(repeats), ci_level=float(level), tune_folds=int(folds),
                   tune_scoring=str(e.get("tune_scoring", "balanced_accuracy")))


@dataclass
class FitResult:
    """What fitting one model on one repeat's split hands back to the experiment.

    Parameters
    ----------
    y_pred : numpy.ndarray
        Predicted test labels (indices into the task's class names) [n_test].
    train_time_s : float
        Wall-clock training time [s].
    extra : dict
        Model-specific extras (best checkpoint, epochs run, tuned parameters, the fitted
        estimator, ...); :func:`gearnet.training.experiment.evaluate` copies the documented ones
        into ``metrics.json``.
    """

    y_pred: Any
    train_time_s: float
    extra: dict = field(default_factory=dict)
