"""The data side's steps on arrays (gearnet.training.prepare): no config, no store, no file.

``prepare_arrays`` is what ``prepare_data`` runs after the store and the features: the split, the
Fisher ranking and selection on the training split only, the scaling fitted there.  Checked on
made-up features where the answer is known: one informative feature among noise, runs kept
whole, nothing of the test split in the fitted statistics, and the settings objects' errors.
"""

from __future__ import annotations

import numpy as np
import pytest

from gearnet.training.prepare import (
    DataSettings,
    FeatureSettings,
    PrepareSettings,
    TaskSettings,
    prepare_arrays,
    select_and_scale,
    split_data,
)

NAMES = ["rms", "kurtosis", "crest", "skewness"]


def _features(seed=0, n_runs=12, per_run=5):
    """Two classes, ``n_runs`` runs each; ``kurtosis`` separates them on channel ``a2`` only."""
    rng = np.random.default_rng(seed)
    y = np.repeat([0, 1], n_runs * per_run)
    runs = np.repeat(np.arange(2 * n_runs), per_run)
    F = rng.normal(size=(y.size, 2, len(NAMES)))
    F[:, 1, 1] += 4.0 * y
    return F, y, runs


def test_prepare_arrays_selects_the_informative_feature_and_keeps_runs_whole():
    F, y, runs = _features()
    out = prepare_arrays(F, y, runs, names=NAMES, channels=["a1", "a2"], class_names=["healthy", "broken"],
                         k=1, scaling="standard", test_fraction=0.25, val_fraction=0.2, seed=3)
    assert out.selected.selection.labels == ["a2:kurtosis"]
    assert out.selected.ranking.table[0].name == "kurtosis" and out.selected.ranking.table[0].channel == "a2"
    sp = out.split
    train, test = sp.split.train, sp.split.test
    assert not set(runs[train]) & set(runs[test])  # grouped by run
    assert not set(runs[sp.fit]) & set(runs[sp.val])
    assert set(sp.fit) | set(sp.val) == set(train)
    assert sorted(np.concatenate([train, test]).tolist()) == list(range(y.size))
    # scaling fitted on the training split only: its scaled features have mean 0 and std 1
    np.testing.assert_allclose(out.X["train"].mean(0), 0.0, atol=1e-12)
    np.testing.assert_allclose(out.X["train"].std(0), 1.0, atol=1e-12)
    assert abs(out.X["test"].mean()) > 1e-6  # ... and not on the test split
    for side, idx in (("train", train), ("fit", sp.fit), ("val", sp.val), ("test", test)):
        assert out.X[side].shape == (idx.size, 1)
        np.testing.assert_array_equal(out.y[side], y[idx])
    mu, sd = F[train, 1, 1].mean(), F[train, 1, 1].std()
    np.testing.assert_allclose(out.X["test"][:, 0], (F[test, 1, 1] - mu) / sd, rtol=1e-10)


def test_prepare_arrays_ignores_the_test_rows_when_ranking():
    """Changing the test split's features changes neither the ranking nor the scaler."""
    F, y, runs = _features(seed=1)
    kwargs = dict(names=NAMES, channels=["a1", "a2"], class_names=["healthy", "broken"], k=2, seed=5)
    a = prepare_arrays(F, y, runs, **kwargs)
    G = F.copy()
    G[a.split.split.test] = 1e6
    b = prepare_arrays(G, y, runs, **kwargs)
    np.testing.assert_array_equal(a.selected.ranking.scores, b.selected.ranking.scores)
    np.testing.assert_array_equal(a.X["train"], b.X["train"])


def test_the_split_record_names_store_indices():
    F, y, runs = _features(seed=2)
    out = prepare_arrays(F, y, runs, names=NAMES, channels=["a1", "a2"], class_names=["h", "b"], k=1,
                         val_fraction=0.2, seed=0)
    kept = np.arange(y.size) * 2 + 7  # e.g. the store rows left after invalid ones were dropped
    rec = out.split_record(kept, seed=0, store="x.h5")
    assert rec["train"] == kept[out.split.split.train].tolist()
    assert rec["test"] == kept[out.split.split.test].tolist()
    assert rec["validation"] == kept[out.split.val].tolist()
    assert (rec["seed"], rec["store"]) == (0, "x.h5")


def test_a_thin_test_split_is_returned_not_printed(capsys):
    F, y, runs = _features(n_runs=3)
    sp = split_data(y, runs, class_names=["healthy", "broken"], test_fraction=0.2, seed=0)
    assert sp.thin_warning is not None and "holds one run of class(es)" in sp.thin_warning
    assert capsys.readouterr() == ("", "")


def test_selection_by_name_and_k_out_of_range():
    F, y, runs = _features()
    sel = select_and_scale(F, y, names=NAMES, channels=["a1", "a2"], chosen=["a1:rms", "a2:crest"])
    assert sel.selection.labels == ["a1:rms", "a2:crest"]
    with pytest.raises(ValueError, match="k must be an integer in"):
        select_and_scale(F, y, names=NAMES, channels=["a1", "a2"], k=99)


def test_settings_objects_name_the_key_the_value_and_what_was_expected():
    with pytest.raises(ValueError, match=r"data.test_fraction=1.5: expected a number in \(0, 1\)"):
        DataSettings.from_mapping({"kind": "store", "path": "x.h5", "test_fraction": 1.5})
    with pytest.raises(ValueError, match=r"data.kind 'hdf' is not supported"):
        DataSettings.from_mapping({"kind": "hdf"})
    with pytest.raises(ValueError, match=r"data.test_loads=\['a'\]: expected numbers only"):
        DataSettings.from_mapping({"kind": "store", "test_loads": ["a"]})
    with pytest.raises(ValueError, match=r"features.k='3': expected an integer >= 1"):
        FeatureSettings.from_mapping({"k": "3"})
    with pytest.raises(ValueError, match=r"seed='x': expected an integer"):
        PrepareSettings.from_mapping({"seed": "x", "data": {"kind": "store"}, "task": {"name": "diagnosis"}})
    s = PrepareSettings.from_mapping({"seed": 4, "data": {"kind": "store", "path": "x.h5", "test_loads": []},
                                      "features": {"k": 2, "channels": ["a1", 2]}, "task": {"name": "detection"},
                                      "model": {"kind": "anfis"}})
    assert s.data.test_loads is None and s.features.channels == ("a1", 2) and s.anfis_output
    assert s.task == TaskSettings(name="detection")
