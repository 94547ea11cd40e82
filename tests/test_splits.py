"""Split protocols: grouped, stratified, leak-free; load-based protocols; task label views."""

from __future__ import annotations

import numpy as np
import pytest

from gearnet.training.splits import make_split, stratified_group_split, validation_split
from gearnet.training.tasks import task_labels


def _design(n_classes=3, runs_per_class=10, per_run=7):
    labels = np.repeat(np.arange(n_classes), runs_per_class * per_run)
    groups = np.repeat(np.arange(n_classes * runs_per_class), per_run)
    return labels, groups


def test_stratified_group_split_is_grouped_and_80_20_per_class():
    labels, groups = _design()
    s = stratified_group_split(labels, groups, 0.2, seed=3)
    assert np.intersect1d(groups[s.train], groups[s.test]).size == 0
    assert np.union1d(s.train, s.test).size == labels.size
    for c in range(3):
        # 10 runs of 7 per class: 2 runs (14 of 70 segments) is exactly 20 %.
        assert (labels[s.test] == c).sum() == 14


def test_stratified_split_reproducible_and_seed_dependent():
    labels, groups = _design()
    a = stratified_group_split(labels, groups, 0.2, seed=1)
    b = stratified_group_split(labels, groups, 0.2, seed=1)
    c = stratified_group_split(labels, groups, 0.2, seed=2)
    np.testing.assert_array_equal(a.test, b.test)
    assert not np.array_equal(a.test, c.test)


def test_split_needs_two_groups_per_class():
    labels = np.array([0, 0, 1, 1])
    groups = np.array([0, 0, 1, 2])
    with pytest.raises(ValueError, match="class 0 has only 1 run"):
        stratified_group_split(labels, groups)


def test_leave_loads_out_and_low_high():
    labels = np.tile([0, 1], 8)
    groups = np.arange(16)
    loads = np.repeat([0.0, 10.0, 50.0, 90.0], 4)
    s = make_split("leave_loads_out", labels, groups, loads, test_loads=[50])
    np.testing.assert_array_equal(np.unique(loads[s.test]), [50.0])
    with pytest.raises(ValueError, match=r"available loads: \[0.0, 10.0, 50.0, 90.0\]"):
        make_split("leave_loads_out", labels, groups, loads, test_loads=[30])
    s = make_split("train_low_test_high", labels, groups, loads, load_threshold=10)
    assert loads[s.train].max() == 10.0 and loads[s.test].min() == 50.0
    with pytest.raises(ValueError, match="unknown data.protocol"):
        make_split("random", labels, groups, loads)


def test_empty_class_in_split_is_an_error():
    labels = np.array([0, 0, 0, 0, 1, 1, 1, 1])
    groups = np.arange(8)
    loads = np.array([0, 0, 50, 50, 0, 0, 0, 0.0])  # class 1 never has load 50
    with pytest.raises(ValueError, match=r"test split .* no segment of class\(es\) \[1\]"):
        make_split("leave_loads_out", labels, groups, loads, test_loads=[50])


def test_validation_split_inside_training_groups():
    labels, groups = _design()
    s = stratified_group_split(labels, groups, 0.2, seed=0)
    fit, val = validation_split(labels, groups, s.train, 0.1, seed=0)
    assert np.intersect1d(groups[fit], groups[val]).size == 0
    assert np.intersect1d(val, s.test).size == 0
    assert set(np.union1d(fit, val)) == set(s.train)


def test_task_labels():
    names = ["healthy", "broken", "crack"]
    y = np.array([0, 1, 2, 0])
    yd, cd = task_labels("detection", names, y, healthy_class="healthy")
    np.testing.assert_array_equal(yd, [0, 1, 1, 0])
    assert cd == ["healthy", "faulty"]
    yg, cg = task_labels("diagnosis", names, y)
    np.testing.assert_array_equal(yg, y)
    with pytest.raises(ValueError, match="needs the healthy class"):
        task_labels("detection", ["good", "bad"], y[:2], healthy_class="healthy")
    with pytest.raises(ValueError, match="expects"):
        task_labels("diagnosis", names, y, expected_classes=["healthy", "broken"])
