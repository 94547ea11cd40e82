"""Outer repeats, their summary and confidence intervals, and the sweep report built on them."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_train import _cfg

from gearnet.store import SignalStore, SignalStoreWriter
from gearnet.training.experiment import run
from gearnet.training.reports.intervals import mean_ci, paired_difference, summarise_repeats

CLASSES = ["healthy", "broken", "crack"]


@pytest.fixture(scope="module")
def small_store(tmp_path_factory):
    """Three classes, 6 runs x 4 segments each, separable by amplitude and impulses."""
    path = tmp_path_factory.mktemp("evalstore") / "small.h5"
    rng = np.random.default_rng(1)
    t = np.arange(256) / 25600.0
    with SignalStoreWriter(path, fs_hz=25600.0, class_names=CLASSES, channel_names=["y1"],
                           segment_samples=256) as w:
        for c in range(3):
            for run_i in range(6):
                x = (1 + 0.3 * c) * np.sin(2 * np.pi * 400 * t)[None, None, :]
                x = x + rng.standard_normal((4, 1, 256)) * 0.1 * (1 + c)
                if c == 1:
                    x[:, :, ::64] += 3.0
                w.append(x, label=c, fault=CLASSES[c], run_id=c * 6 + run_i, speed_rpm=1200.0,
                         load_nm=11.0)
    return path


def test_ci_matches_a_hand_computation():
    # values 0.80, 0.90, 1.00: mean 0.9, s = 0.1 (ddof 1), t_{0.975, 2} = 4.3027 (t table),
    # half-width 4.3027 * 0.1 / sqrt(3) = 0.24841
    s = mean_ci([0.80, 0.90, 1.00])
    assert s["mean"] == pytest.approx(0.9, abs=1e-12)
    assert s["std"] == pytest.approx(0.1, abs=1e-12)
    assert s["ci"] == pytest.approx([0.9 - 0.24841, 0.9 + 0.24841], abs=2e-5)
    # 90 %: t_{0.95, 2} = 2.9200 -> half-width 0.16859
    assert mean_ci([0.80, 0.90, 1.00], level=0.90)["ci"] == pytest.approx([0.73141, 1.06859], abs=2e-5)
    # a single value has no interval
    assert mean_ci([0.7]) == {"mean": 0.7, "std": None, "ci": None, "n": 1}


def test_paired_difference_and_tie_by_hand():
    # d = 0.05, 0.00, 0.10: mean 0.05, s 0.05, half-width 4.3027 * 0.05 / sqrt(3) = 0.12421
    d = paired_difference([0.90, 0.95, 1.00], [0.85, 0.95, 0.90])
    assert d["mean"] == pytest.approx(0.05, abs=1e-12)
    assert d["ci"] == pytest.approx([0.05 - 0.12421, 0.05 + 0.12421], abs=2e-5)
    assert d["tie"] is True
    # d = 0.10, 0.11, 0.12: mean 0.11, s 0.01, half-width 0.024841 -> [0.0852, 0.1348], no tie
    d = paired_difference([1.0, 1.0, 1.0], [0.90, 0.89, 0.88])
    assert d["ci"] == pytest.approx([0.11 - 0.024841, 0.11 + 0.024841], abs=2e-5)
    assert d["tie"] is False
    with pytest.raises(ValueError, match="equal counts"):
        paired_difference([1.0, 0.9], [1.0])


def test_summary_keys():
    reps = [{"accuracy": a, "balanced_accuracy": a - 0.1, "macro_f1": a - 0.2} for a in (0.8, 0.9, 1.0)]
    s = summarise_repeats(reps)
    assert s["accuracy_mean"] == pytest.approx(0.9) and s["accuracy_std"] == pytest.approx(0.1)
    assert s["accuracy_ci95"] == pytest.approx([0.65159, 1.14841], abs=2e-5)
    assert s["balanced_accuracy_mean"] == pytest.approx(0.8) and s["macro_f1_mean"] == pytest.approx(0.7)


def test_repeats_are_grouped_and_summarised(tmp_path, small_store):
    cfg = _cfg(tmp_path, ["model=knn", "data=store", f"data.path={small_store}", "evaluation.repeats=3"])
    metrics = run(cfg, tmp_path)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    reps = saved["repeats"]
    assert [r["seed"] for r in reps] == [42, 43, 44]
    runs = SignalStore(small_store).run_ids
    tests = []
    for r in range(3):
        folder = tmp_path if r == 0 else tmp_path / "repeats" / str(r)
        split = json.loads((folder / "split.json").read_text())
        assert split["seed"] == 42 + r
        # grouped: no run on both sides of any repeat's split
        assert not set(runs[split["train"]]) & set(runs[split["test"]])
        assert len(split["train"]) + len(split["test"]) == len(runs)
        assert (folder / "fisher_ranking.csv").is_file()
        tests.append(frozenset(split["test"]))
        cm = np.array(reps[r]["confusion_matrix"])
        assert reps[r]["accuracy"] == pytest.approx(np.trace(cm) / cm.sum())
    assert len(set(tests)) == 3  # different seeds draw different grouped splits
    accs = np.array([r["accuracy"] for r in reps])
    s = saved["summary"]
    assert s["repeats"] == 3
    assert s["accuracy_mean"] == pytest.approx(accs.mean())
    assert s["accuracy_std"] == pytest.approx(accs.std(ddof=1))
    from scipy import stats

    half = stats.t.ppf(0.975, 2) * accs.std(ddof=1) / np.sqrt(3)
    assert s["accuracy_ci95"] == pytest.approx([accs.mean() - half, accs.mean() + half])
    assert "balanced_accuracy_mean" in s and "macro_f1_mean" in s
    assert metrics["test"]["accuracy"] == reps[0]["accuracy"]  # top level = repeat 0


def test_report_pairs_repeats_by_split(tmp_path, small_store):
    from gearnet.training.reports.sweep import write_report

    for model in ("anfis", "knn"):
        out = tmp_path / "sweep" / model
        cfg = _cfg(out, [f"model={model}", "data=store", f"data.path={small_store}", "evaluation.repeats=3",
                         "trainer.max_epochs=2"])
        run(cfg, out)
    rep = write_report(tmp_path / "sweep")
    md = rep["markdown"]
    assert "| k | anfis | knn |" in md and "ANFIS minus each baseline" in md
    a = json.loads((tmp_path / "sweep" / "anfis" / "metrics.json").read_text())["repeats"]
    b = json.loads((tmp_path / "sweep" / "knn" / "metrics.json").read_text())["repeats"]
    assert [r["test_split_sha1"] for r in a] == [r["test_split_sha1"] for r in b]  # same splits
    d = paired_difference([r["accuracy"] for r in a], [r["accuracy"] for r in b])
    from gearnet.training.reports.sweep import format_difference

    assert format_difference(d) in md
    accs = [r["accuracy"] for r in a]
    s = mean_ci(accs)
    cell = f"{s['mean']:.3f} ± {(s['ci'][1] - s['ci'][0]) / 2:.3f}"
    assert cell in md


def test_report_keeps_feature_sets_and_protocols_apart(tmp_path):
    """Runs that differ in features.set or data.protocol are rows of their own, not pooled
    (the default results block sweeps both, and protocol unit beside run is the point)."""
    from gearnet.training.reports.sweep import collect_runs, summarise

    accs = {("paper", "unit"): 0.5, ("all", "unit"): 0.7, ("paper", "run"): 0.9, ("all", "run"): 1.0}
    for i, ((fset, protocol), acc) in enumerate(accs.items()):
        d = tmp_path / str(i)
        d.mkdir()
        (d / "metrics.json").write_text(json.dumps({
            "task": "diagnosis", "model": "knn", "feature_set": fset, "protocol": protocol,
            "selected_features": [{"name": "rms"}], "test": {"accuracy": acc, "balanced_accuracy": acc,
                                                             "macro_f1": acc}}))
    keys, rows = summarise(collect_runs(tmp_path))
    assert "feature_set" in keys and "protocol" in keys
    got = {(r["feature_set"], r["protocol"]): r["accuracy"] for r in rows}
    assert got == pytest.approx(accs)


def test_report_keeps_feature_sets_apart(tmp_path):
    """A sweep over features.set=paper,all: one row per set (they were pooled into one cell)."""
    from gearnet.training.reports.sweep import write_report

    for i, (fset, acc) in enumerate((("paper", 0.5), ("all", 0.9))):
        d = tmp_path / "sweep" / str(i)
        d.mkdir(parents=True)
        reps = [{"seed": s, "test_split_sha1": str(s), "accuracy": acc + 0.01 * s, "balanced_accuracy": acc,
                 "macro_f1": acc} for s in range(3)]
        (d / "metrics.json").write_text(json.dumps({
            "task": "detection", "model": "knn", "feature_set": fset, "selected_features": [{"name": "x"}],
            "train_time_s": 0.1,
            "test": reps[0], "repeats": reps}))
    md = write_report(tmp_path / "sweep")["markdown"]
    assert "| model | k | feature_set |" in md
    assert "| knn | 1 | all | 0.910 ± " in md and "| knn | 1 | paper | 0.510 ± " in md
