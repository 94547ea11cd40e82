"""The model side's settings objects (issue 36 item 1): built from plain mappings, no Hydra, one
ValueError naming the key, the value and what was expected."""

from __future__ import annotations

import dataclasses

import pytest

from gearnet.training.model_settings import (
    AnfisSettings,
    EvaluationSettings,
    ModelSettings,
    SignalSettings,
    SklearnSettings,
    TrainerSettings,
)

ANFIS = {"name": "anfis", "kind": "anfis", "n_mfs": 2, "rules": "grid", "n_rules": None, "learning": "hybrid",
         "step_rule": "matlab", "initial_step": 0.01, "lr": 0.01, "ridge": 1e-8, "batch_size": 64, "tune": False,
         "tune_grid": [{"rules": ["grid"], "n_mfs": [2, 3]}]}
CNN = {"name": "cnn", "kind": "signal", "input": "raw", "hidden": 100, "dropout": 0.0, "lr": 1e-3,
       "weight_decay": 0.0, "batch_size": 64, "tune": False, "tune_grid": {"lr": [1e-3, 3e-3]}}


def test_each_kind_gets_its_own_typed_parameters():
    a = ModelSettings.from_mapping(ANFIS, options={"anfis": "anfis", "svm": "sklearn"})
    assert isinstance(a.params, AnfisSettings) and a.params.n_mfs == 2 and a.params.ridge == 1e-8
    assert a.tune_grid == ({"rules": ["grid"], "n_mfs": [2, 3]},)
    s = ModelSettings.from_mapping({"name": "svm", "kind": "sklearn", "estimator": {"_target_": "sklearn.svm.SVC"}})
    assert isinstance(s.params, SklearnSettings) and s.params.estimator == {"_target_": "sklearn.svm.SVC"}
    c = ModelSettings.from_mapping(CNN)
    assert isinstance(c.params, SignalSettings) and c.params.hidden == 100 and c.params.hybrid is False
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.name = "other"


@pytest.mark.parametrize("group, override, message", [
    (ANFIS, {"n_mfs": "abc"}, "model.n_mfs='abc': expected an integer >= 1 (MFs per input) or a list of them"),
    (ANFIS, {"lr": 0}, "model.lr=0: expected a number > 0"),
    (ANFIS, {"ridge": -1.0}, "model.ridge=-1.0: expected a number >= 0 or null"),
    (ANFIS, {"kind": "xgb"}, "model.kind 'xgb' is not supported; valid: ['anfis', 'sklearn', 'signal']"),
    (ANFIS, {"tune": True, "tune_grid": None}, "model.tune=true but model 'anfis' has no tune_grid"),
    (ANFIS, {"tune_grid": {"n_mfs": 3}}, "model.tune_grid.n_mfs must be a non-empty list, got 3"),
    (CNN, {"input": "spectrum"}, "model.input='spectrum': expected one of ['raw', 'angle', 'residual']"),
    (CNN, {"dropout": 1.0}, "model.dropout=1.0: expected a number in [0, 1)"),
    (CNN, {"hybrid": True}, "model.hybrid=True: expected false: the least-squares step needs the ANFIS head"),
    ({"name": "svm", "kind": "sklearn"}, {}, "model.estimator=None: expected a mapping with a _target_"),
])
def test_bad_model_settings_name_the_key(group, override, message):
    with pytest.raises(ValueError) as err:
        ModelSettings.from_mapping({**group, **override})
    assert message in str(err.value)


def test_the_model_name_must_be_an_option_of_its_kind():
    with pytest.raises(ValueError, match=r"model.name 'foo' is not a model option of kind 'anfis'; valid: \['anfis'\]"):
        ModelSettings.from_mapping({**ANFIS, "name": "foo"}, options={"anfis": "anfis", "svm": "sklearn"})


def test_tuned_settings_are_validated_again_and_keep_the_rest():
    a = ModelSettings.from_mapping(ANFIS)
    t = a.tuned({"n_mfs": 3})
    assert t.params.n_mfs == 3 and t.params.rules == "grid" and t.tune_grid == a.tune_grid and a.params.n_mfs == 2
    with pytest.raises(ValueError, match="model.n_mfs=0"):
        a.tuned({"n_mfs": 0})


def test_trainer_and_evaluation_settings():
    t = TrainerSettings.from_mapping({"max_epochs": 5, "enable_progress_bar": None, "accelerator": "cpu"})
    assert t.max_epochs == 5 and t.num_threads == 1 and t.deterministic is True
    with pytest.raises(ValueError, match="trainer.max_epochs=0: expected an integer >= 1"):
        TrainerSettings.from_mapping({"max_epochs": 0})
    with pytest.raises(ValueError, match="trainer.enable_progress_bar='yes'"):
        TrainerSettings.from_mapping({"enable_progress_bar": "yes"})
    e = EvaluationSettings.from_mapping(None)
    assert (e.repeats, e.ci_level, e.tune_folds, e.tune_scoring) == (1, 0.95, 3, "balanced_accuracy")
    with pytest.raises(ValueError, match="evaluation.repeats must be an integer >= 1, got 0"):
        EvaluationSettings.from_mapping({"repeats": 0})
    with pytest.raises(ValueError, match="evaluation.tune_folds must be >= 2, got 1"):
        EvaluationSettings.from_mapping({"tune_folds": 1})


def test_estimators_are_built_from_target_mappings_without_hydra():
    from gearnet.utils.targets import build_from_target

    for build in (build_from_target,):
        est = build({"_target_": "sklearn.ensemble.RandomForestClassifier", "n_estimators": 7, "random_state": 3})
        assert type(est).__name__ == "RandomForestClassifier" and est.n_estimators == 7
        with pytest.raises(ValueError, match="cannot be imported"):
            build({"_target_": "sklearn.nothing.Here"})
        with pytest.raises(ValueError, match="refuses its arguments"):
            build({"_target_": "sklearn.svm.SVC", "colour": "red"})
