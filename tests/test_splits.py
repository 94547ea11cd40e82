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


def _units_design(n_classes=3, units_per_class=4, runs_per_unit=3, per_run=5):
    """Classes x units x runs x segments, unit and run ids unique over the whole store."""
    n_runs = n_classes * units_per_class * runs_per_unit
    labels = np.repeat(np.arange(n_classes), units_per_class * runs_per_unit * per_run)
    groups = np.repeat(np.arange(n_runs), per_run)
    units = np.repeat(np.arange(n_classes * units_per_class), runs_per_unit * per_run)
    return labels, groups, units


@pytest.mark.parametrize("seed", range(6))
def test_unit_protocol_never_puts_a_unit_on_both_sides(seed):
    labels, groups, units = _units_design()
    s = make_split("unit", labels, groups, units=units, test_fraction=0.2, seed=seed)
    assert s.protocol == "unit"
    assert np.intersect1d(units[s.train], units[s.test]).size == 0
    assert np.union1d(s.train, s.test).size == labels.size
    for c in range(3):  # 4 units of 15 segments: one unit (25 %) is nearest to 20 %
        test_units = np.unique(units[s.test][labels[s.test] == c])
        assert test_units.size == 1
    # the stratified-by-run protocol on the same data does mix units (what unit protocol avoids)
    r = make_split("stratified", labels, groups, test_fraction=0.2, seed=seed)
    assert np.intersect1d(units[r.train], units[r.test]).size > 0


def test_unit_protocol_needs_two_units_per_class():
    labels, groups, units = _units_design(units_per_class=1)
    with pytest.raises(ValueError, match=r"only 1 unit\(s\).*data.units_per_class >= 2"):
        make_split("unit", labels, groups, units=units)
    with pytest.raises(ValueError, match="unit_id"):
        make_split("unit", labels, groups, units=None)
    with pytest.raises(ValueError, match="unknown unit"):
        make_split("unit", labels, groups, units=np.full(labels.shape, -1))


def test_run_protocol_uses_one_unit_per_class_split_by_run():
    labels, groups, units = _units_design(runs_per_unit=5)
    seen = set()
    for seed in range(8):
        s = make_split("run", labels, groups, units=units, test_fraction=0.2, seed=seed)
        assert s.protocol == "run"
        used = np.concatenate([s.train, s.test])
        for c in range(3):
            in_c = used[labels[used] == c]
            assert np.unique(units[in_c]).size == 1  # one gear per class
            seen.add(int(units[in_c][0]))
            # the unit's 5 runs of 5: one run (20 %) tests, the gear is seen on both sides
            assert np.unique(groups[s.test][labels[s.test] == c]).size == 1
            assert np.unique(units[s.test][labels[s.test] == c]) == np.unique(units[in_c])
        assert np.intersect1d(groups[s.train], groups[s.test]).size == 0
    assert len(seen) > 3  # the seed draws the unit of each class
    # without units (recordings) it is the grouped-by-run split of everything
    s = make_split("run", labels, groups, units=None, test_fraction=0.2, seed=1)
    assert np.union1d(s.train, s.test).size == labels.size


def test_validation_and_tuning_groups_follow_the_protocol():
    from gearnet.training.splits import split_groups

    labels, groups, units = _units_design()
    s = make_split("unit", labels, groups, units=units, seed=0)
    g = split_groups("unit", groups, units)
    fit, val = validation_split(labels, g, s.train, 0.1, seed=0)
    assert val.size and np.intersect1d(units[fit], units[val]).size == 0
    np.testing.assert_array_equal(split_groups("run", groups, units), groups)


def test_gear_protocols_draw_gears_per_fault_class_in_detection():
    """Detection merges five fault classes into "faulty": protocol run still keeps one gear set
    per fault class (not one faulty gear set), and unit tests a gear set of every fault."""
    store_labels, groups, units = _units_design(n_classes=6, runs_per_unit=5)
    detection = (store_labels > 0).astype(int)
    for seed in range(4):
        s = make_split("run", detection, groups, units=units, strata=store_labels, seed=seed)
        used = np.concatenate([s.train, s.test])
        assert [np.unique(units[used][store_labels[used] == c]).size for c in range(6)] == [1] * 6
        assert set(store_labels[s.test]) == set(range(6))  # every fault class is tested
        u = make_split("unit", detection, groups, units=units, strata=store_labels, seed=seed)
        assert set(store_labels[u.test]) == set(range(6))
        assert np.intersect1d(units[u.train], units[u.test]).size == 0


def _recordings(per_file=5):
    """Files of 2 cases x 3 speeds x 2 loads x 2 acquisitions, ``per_file`` windows each."""
    rows = [(case, speed, load, acq) for case in (0, 1) for speed in (30.0, 40.0, 50.0)
            for load in ("High", "Low") for acq in (1, 2)]
    files = np.repeat(np.arange(len(rows)), per_file)
    case, speed, load, acq = (np.asarray([r[i] for r in rows])[files] for i in range(4))
    return case.astype(int), files, {"speed_hz": speed.astype(float), "load": load, "acquisition": acq.astype(int)}


@pytest.mark.parametrize("protocol,what,values", [("leave_speeds_out", "speed_hz", [30.0, 40.0, 50.0]),
                                                  ("leave_load_out", "load", ["High", "Low"]),
                                                  ("leave_acquisition_out", "acquisition", [1, 2])])
def test_leave_a_condition_out_never_shows_the_test_condition_in_training(protocol, what, values):
    labels, files, cond = _recordings()
    held = []
    for seed in range(len(values)):
        sp = make_split(protocol, labels, files, seed=seed, conditions=cond)
        train, test = set(cond[what][sp.train].tolist()), set(cond[what][sp.test].tolist())
        assert not train & test and train | test == set(values)
        assert not set(files[sp.train]) & set(files[sp.test])  # a file's windows on one side
        assert sp.train.size + sp.test.size == files.size
        held.append(sorted(test))
    # no held-out value given: seeds 0..n-1 hold out each value once, in sorted order
    assert held == [[v] for v in sorted(values)]


def test_leave_speeds_out_given_speeds_and_bad_ones():
    labels, files, cond = _recordings()
    sp = make_split("leave_speeds_out", labels, files, conditions=cond, held_out={"speed_hz": [30.0, 50.0]})
    assert sorted(set(cond["speed_hz"][sp.test])) == [30.0, 50.0] and set(cond["speed_hz"][sp.train]) == {40.0}
    assert sp.test.size == 2 * files.size // 3
    with pytest.raises(ValueError, match=r"data\.test_speeds_hz=\[35\.0\]: expected values among those in the data, "
                                         r"\[30\.0, 40\.0, 50\.0\]"):
        make_split("leave_speeds_out", labels, files, conditions=cond, held_out={"speed_hz": [35.0]})
    with pytest.raises(ValueError, match="holds out every speed_hz"):
        make_split("leave_speeds_out", labels, files, conditions=cond, held_out={"speed_hz": [30, 40, 50]})
    one = {k: v[cond["acquisition"] == 1] for k, v in cond.items()}
    keep = cond["acquisition"] == 1
    with pytest.raises(ValueError, match=r"leave_acquisition_out needs segments of at least two acquisition values"
                                         r" to hold one out; the data has only \[1\]"):
        make_split("leave_acquisition_out", labels[keep], files[keep], conditions=one)
    with pytest.raises(ValueError, match="needs the speed_hz of every segment"):
        make_split("leave_speeds_out", labels, files)


def test_held_out_settings_are_checked():
    from gearnet.training.prepare import DataSettings

    d = DataSettings.from_mapping({"kind": "phm2009", "test_speeds_hz": [40], "test_load": "High"})
    assert d.held_out == {"speed_hz": (40.0,), "load": ("High",)}
    assert DataSettings.from_mapping({"kind": "phm2009"}).held_out == {}
    with pytest.raises(ValueError, match=r"data\.test_acquisitions=\[1\.5\]: expected acquisition numbers"):
        DataSettings.from_mapping({"kind": "phm2009", "test_acquisitions": [1.5]})
    with pytest.raises(ValueError, match=r"data\.test_speeds_hz=\[\]: expected a list of speeds in Hz"):
        DataSettings.from_mapping({"kind": "phm2009", "test_speeds_hz": []})
