"""The detectability study: its statistics against scipy/hand-worked values, and one tiny end-to-end run."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from scipy import stats

from gearnet.studies.detectability import (
    CellResult,
    add_measurement_noise,
    grouped_splits,
    mean_ci,
    min_severity,
    severity_params,
    split_groups,
)


def test_mean_ci_is_the_t_interval_of_the_mean():
    v = [0.8, 0.9, 0.85, 1.0, 0.75]
    m, lo, hi = mean_ci(v)
    ref = stats.t.interval(0.95, len(v) - 1, loc=np.mean(v), scale=stats.sem(v))
    assert m == pytest.approx(np.mean(v))
    assert (lo, hi) == pytest.approx(ref, rel=1e-12)
    assert mean_ci([0.7]) == (0.7, 0.7, 0.7)
    assert mean_ci([0.9, 1.0, 1.0], bounds=(0.0, 1.0))[2] == 1.0  # clipped
    assert mean_ci([1.0, 1.0, 1.0]) == (1.0, 1.0, 1.0)


def test_grouped_splits_never_share_a_run_and_keep_both_classes():
    y = np.repeat([0, 1], 20)
    runs = np.repeat(np.arange(8), 5)
    splits = grouped_splits(y, runs, repeats=4, n_folds=4, seed=3)
    assert len(splits) == 4
    for tr, te in splits:
        assert not set(runs[tr]) & set(runs[te])
        assert set(y[te]) == {0, 1}
    assert any(not np.array_equal(splits[0][1], s[1]) for s in splits[1:])  # repeats differ
    with pytest.raises(ValueError, match="at least 5 runs per class"):
        grouped_splits(y, runs, repeats=1, n_folds=5, seed=0)


def test_study_splits_keep_units_whole_under_protocol_unit():

    y = np.repeat([0, 1], 40)
    runs = np.repeat(np.arange(16), 5)
    units = np.repeat(np.arange(8), 10)  # 4 units per class, 2 runs each
    groups, what = split_groups("unit", runs, units)
    assert what == "units"
    for tr, te in grouped_splits(y, groups, 6, 4, seed=1, what=what):
        assert not set(units[tr]) & set(units[te])  # test gears never seen in training
        assert [np.unique(units[te][y[te] == c]).size for c in (0, 1)] == [1, 1]
    groups, what = split_groups("run", runs, units)
    assert what == "runs" and groups is runs
    with pytest.raises(ValueError, match="at least 5 units per class, got 4: raise data.units_per_class"):
        grouped_splits(y, units, 1, 5, seed=0, what="units")


def test_noise_has_one_absolute_level_set_from_the_healthy_reference():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(size=(4, 1, 5000)) * 3.0, rng.normal(size=(4, 1, 5000))])
    healthy = np.repeat([False, True], 4)  # the quiet half is the reference
    noisy = add_measurement_noise(x, healthy, 10.0, seed=1)
    p_ref = np.mean(x[healthy] ** 2)
    for sel in (healthy, ~healthy):  # the same noise power in both classes: P_ref / 10
        assert np.mean((noisy - x)[sel] ** 2) == pytest.approx(p_ref / 10.0, rel=0.03)
    assert add_measurement_noise(x, healthy, None, seed=1) is x
    with pytest.raises(ValueError, match="no reference"):
        add_measurement_noise(x, np.zeros(8, bool), 10.0, seed=1)


def test_min_severity_takes_the_smallest_grid_value_reaching_the_threshold():
    cells = [CellResult("crack", "depth_m", v, 20.0, "gear", accs) for v, accs in
             ((3e-3, [0.95, 0.97]), (1e-3, [0.6, 0.7]), (2e-3, [0.9, 0.92]))]
    cells.append(CellResult("crack", "depth_m", 3e-3, 20.0, "paper", [0.5, 0.6]))
    out = {m["feature_set"]: m for m in min_severity(cells, 0.9)}
    assert out["gear"]["min_severity"] == 2e-3 and out["gear"]["accuracy"] == pytest.approx(0.91)
    assert out["paper"]["min_severity"] is None


def test_severity_grid_points_are_checked_against_the_physics():
    assert severity_params("crack", {"param": "depth_m", "fixed": {}}, 1e-3) == {"depth_m": 1e-3}
    assert severity_params("chipped", {"param": "height_m", "fixed": {"width_m": 4e-3}}, 1e-3) == {
        "width_m": 4e-3, "height_m": 1e-3}
    with pytest.raises(ValueError, match="study.faults.crack"):
        severity_params("crack", {"param": "depth_m"}, 1.0)  # deeper than the tooth
    from gearnet.physics.mesh.faults import make_fault

    try:
        make_fault("broken", loss_fraction=0.5)
        has_partial = True
    except ValueError:
        has_partial = False
    got = severity_params("broken", {"param": "loss_fraction"}, 0.5)
    assert got == ({"loss_fraction": 0.5} if has_partial else None)
    assert severity_params("broken", {"param": "loss_fraction"}, 1.0) in ({}, {"loss_fraction": 1.0})


def test_tiny_study_end_to_end(tmp_path):
    from gearnet.cli import main

    out = tmp_path / "study"
    rc = main(["detectability", "--no-progress", "--out", str(out), "study.repeats=2", "study.n_folds=2",
               "data.segments_per_class=10", "data.run_s=0.4", "data.units_per_class=2", "study.snr_db=[null,10]",
               "~study.faults.chipped", "~study.faults.pitting", "~study.faults.wear", "~study.faults.broken",
               "study.faults.crack.values=[3.5e-3]", "study.diagnosis.segments_per_class=10",
               "study.classifier.n_estimators=10"])
    assert rc == 0
    for name in ("detectability.csv", "detectability.md", "min_severity.csv", "min_severity.md", "crack.png",
                 "diagnosis.csv", "diagnosis.md", "config.yaml", "summary.json"):
        assert (out / name).is_file(), name
    rows = list(csv.DictReader((out / "detectability.csv").open()))
    assert {(r["snr_db"], r["feature_set"]) for r in rows} == {("inf", "paper"), ("inf", "gear"),
                                                               ("10", "paper"), ("10", "gear")}
    for r in rows:
        assert 0.0 <= float(r["mean_accuracy"]) <= 1.0 and int(r["repeats"]) == 2
    diag = list(csv.DictReader((out / "diagnosis.csv").open()))
    assert [d["feature_set"] for d in diag] == ["paper", "all"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cells"] == 4
    assert summary["speed_source"] == ["tachometer"]  # the TSA follows the simulated tachometer
    # the output folder is never overwritten
    assert main(["detectability", "--no-progress", "--out", str(out)]) == 2


def test_learned_set_trains_cnn_anfis_on_the_windows_of_each_split():
    from gearnet.studies.learned import fit_score_learned

    rng = np.random.default_rng(0)
    x = rng.normal(size=(40, 1, 1024)) * 0.3 + np.sin(2 * np.pi * np.arange(1024) / 32.0)
    y = np.repeat([0, 1], 20)
    x[y == 1, 0, ::128] += 4.0  # an impulse train: the fault
    test = np.r_[0:5, 20:25]
    train = np.setdiff1d(np.arange(40), test)
    a = fit_score_learned(x, y, train, test, {"epochs": 15}, seed=1)
    assert a == 1.0
    first = fit_score_learned(x, y, train, test, {"epochs": 3}, seed=2)
    assert first == fit_score_learned(x, y, train, test, {"epochs": 3}, seed=2)
    with pytest.raises(ValueError, match="study.learned: unknown key"):
        fit_score_learned(x, y, train, test, {"epoch": 3})


@pytest.mark.slow
def test_tiny_study_with_the_learned_set(tmp_path):
    from gearnet.cli import main

    out = tmp_path / "study"
    assert main(["detectability", "--no-progress", "--out", str(out), "study.repeats=2", "study.n_folds=2",
                 "data.segments_per_class=10", "data.run_s=0.4", "data.units_per_class=2", "study.snr_db=[null]",
                 "~study.faults.chipped", "~study.faults.pitting", "~study.faults.wear", "~study.faults.broken",
                 "study.faults.crack.values=[3.5e-3]", "study.diagnosis.segments_per_class=10",
                 "study.feature_sets=[paper,cnn_anfis]", "study.diagnosis.feature_sets=[paper,cnn_anfis]",
                 "study.learned.epochs=5", "study.classifier.n_estimators=10"]) == 0
    rows = list(csv.DictReader((out / "detectability.csv").open()))
    assert {r["feature_set"] for r in rows} == {"paper", "cnn_anfis"}
    assert "| paper | cnn_anfis |" in (out / "min_severity.md").read_text()  # the table's cnn_anfis column
    assert [d["feature_set"] for d in csv.DictReader((out / "diagnosis.csv").open())] == ["paper", "cnn_anfis"]


def test_the_load_axis_runs_the_study_at_each_load_and_tabulates_them(tmp_path, monkeypatch):
    """study.loads_nm: one whole study per load (data.load_nm replaced, everything else the same),
    each into its own folder, and the smallest severity per fault, SNR, load and set side by
    side; the table's cells are the per-load studies' own (hand-made summaries here)."""
    from gearnet.studies import detectability_loads as dl
    from gearnet.studies.detectability import DetectabilitySettings

    seen = []

    def fake_study(cfg, out_dir):
        seen.append((cfg.data["load_nm"], cfg.data["segment_s"], out_dir.name))
        small = 1e-3 if cfg.data["load_nm"] > 50 else None
        return {"wall_s": 1.0, "diagnosis": [{"feature_set": "paper", "snr_db": 20.0, "mean": 0.5, "ci_low": 0.4,
                                              "ci_high": 0.6}],
                "min_severity": [{"fault": "crack", "param": "depth_m", "snr_db": 20.0, "feature_set": s,
                                  "min_severity": small if s == "gear" else None} for s in ("paper", "gear")]}

    monkeypatch.setattr(dl, "run_study", fake_study)
    cfg = DetectabilitySettings(data={"load_nm": 69.6, "segment_s": 0.1, "fs_hz": 25600}, physics={}, seed=1,
                                snr_db=(20.0,), feature_sets=("paper", "gear"), tacho=True, k=3, classifier={},
                                repeats=2, n_folds=2, detect_threshold=0.9, faults={}, gear=None, diagnosis={},
                                learned=None, progress=False, record={"seed": 1})
    summary = dl.run_load_study(cfg, tmp_path, [11.0, 69.6])
    assert seen == [(11.0, 0.1, "load_11nm"), (69.6, 0.1, "load_69.6nm")]
    assert summary["loads_nm"] == [11.0, 69.6] and summary["wall_s"] == 2.0
    md = (tmp_path / "min_severity_by_load.md").read_text()
    assert "| fault (severity) | SNR (dB) | 11 N·m paper | 11 N·m gear | 69.6 N·m paper | 69.6 N·m gear |" in md
    assert "| crack (depth_m) | 20 | — | — | — | 1 mm |" in md
    csv_rows = list(csv.DictReader((tmp_path / "min_severity_by_load.csv").open()))
    assert [(r["load_nm"], r["feature_set"], r["min_severity"]) for r in csv_rows] == [
        ("11", "paper", ""), ("11", "gear", ""), ("69.6", "paper", ""), ("69.6", "gear", "0.001")]
    assert "| 69.6 | paper | 20 | 0.500 [0.400, 0.600] |" in (tmp_path / "diagnosis_by_load.md").read_text()
    with pytest.raises(ValueError, match=r"study.loads_nm = \[11.0, 11.0\]: expected distinct"):
        dl.run_load_study(cfg, tmp_path / "again", [11.0, 11.0])


@pytest.mark.parametrize("loads", ["[0]", "[]", "[fast]"])
def test_a_bad_load_axis_names_the_key(loads):
    from gearnet.config import compose, plain
    from gearnet.studies.detectability import DetectabilitySettings

    cfg = plain(compose([f"study.loads_nm={loads}"], config_name="detectability"))
    with pytest.raises(ValueError, match="study.loads_nm"):
        DetectabilitySettings.from_mapping(cfg)
