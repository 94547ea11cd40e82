"""features.redundancy=correlation: near-duplicate candidates skipped down the Fisher ranking (issue 35)."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from gearnet.features import rank_features, select_features
from gearnet.features.selection import max_abs_correlation
from gearnet.training.prepare import FeatureSettings
from gearnet.training.prepare.steps import prepare_arrays


def _duplicated(seed: int = 0, n_per_class: int = 40):
    """Candidates a, b, c, a2 on one channel: a separates the classes best, a2 = 3 a + 1 is its
    exact affine copy (r = 1, the same Fisher score), b the next, c noise."""
    rng = np.random.default_rng(seed)
    y = np.repeat([0, 1, 2], n_per_class)
    a = y * 2.0 + rng.normal(size=y.size)
    b = y * 1.0 + rng.normal(size=y.size)
    c = rng.normal(size=y.size)
    F = np.stack([a, b, c, 3.0 * a + 1.0], axis=1)[:, None, :]  # [n, 1 channel, 4]
    return F, y, ["a", "b", "c", "a2"]


def test_a_duplicated_column_is_selected_once_and_the_ranking_file_says_why():
    F, y, names = _duplicated()
    ranking = rank_features(F, y, names=names, channels=["x"])
    # the copy has the same J as its original (J is invariant under x -> 3 x + 1)
    assert ranking.scores[3] == pytest.approx(ranking.scores[0], rel=1e-12)
    plain = select_features(ranking, k=2)
    assert sorted(plain.labels) == ["a", "a2"]  # the paper's top 2: both copies
    # which twin ranks first is up to rounding; the other one is the duplicate
    first, second = (names[i] for i in ranking.order[:2])
    assert {first, second} == {"a", "a2"}
    guarded = select_features(ranking, k=2, redundancy="correlation", max_correlation=0.95, features=F)
    assert sorted(guarded.labels) == sorted([first, "b"])
    assert [(names[i], names[j]) for i, j, _ in guarded.skipped] == [(second, first)]
    assert guarded.skipped[0][2] == pytest.approx(1.0, abs=1e-12)
    rows = list(csv.DictReader(io.StringIO(ranking.csv_text(guarded))))
    by_name = {r["name"]: r for r in rows}
    assert by_name[first]["selected"] == "1" and by_name["b"]["selected"] == "1"
    assert by_name[second]["selected"] == "0"
    assert by_name[second]["note"] == (f"skipped: |r| = 1.000000 with {first} (selected) > "
                                       "features.max_correlation = 0.95")
    assert by_name["c"]["note"] == ""  # below the cut, never examined


def test_the_bound_follows_numpy_corrcoef_on_a_hand_built_pair():
    # x and y = x + e with e orthogonal to x (both centred): r = |x| / sqrt(|x|^2 + |e|^2) exactly
    x = np.array([-3.0, -1.0, 1.0, 3.0] * 5)
    e = np.array([1.0, -1.0, -1.0, 1.0] * 5) * 0.5  # sum(x e) = 0, sum(e) = 0
    r = np.sqrt((x @ x) / (x @ x + e @ e))
    assert np.corrcoef(x, x + e)[0, 1] == pytest.approx(r, rel=1e-12)
    yl = np.array([0, 0, 1, 1] * 5)
    F = np.stack([x, x + e, np.arange(20.0) % 3], axis=1)
    ranking = rank_features(F, yl, names=["x", "xe", "z"], channels=["c"])
    assert list(ranking.order[:2]) == [0, 1]  # x is the better separator, x + e next
    below = select_features(ranking, k=2, redundancy="correlation", max_correlation=r - 1e-9, features=F)
    above = select_features(ranking, k=2, redundancy="correlation", max_correlation=r + 1e-9, features=F)
    assert below.labels == ["x", "z"] and above.labels == ["x", "xe"]
    assert max_abs_correlation(below.apply(F)) == pytest.approx(abs(np.corrcoef(x, F[:, 2])[0, 1]), rel=1e-12)


def test_prepare_arrays_keeps_the_selected_features_below_the_bound_on_the_training_split():
    F, y, names = _duplicated(seed=3, n_per_class=60)
    out = prepare_arrays(F, y, np.arange(y.size) // 4, names=names, channels=["x"], class_names=["p", "q", "r"],
                         k=3, redundancy="correlation", max_correlation=0.95)
    sel = out.selected.selection
    assert not {"a", "a2"} <= set(sel.labels)
    train = out.split.split.train
    R = np.corrcoef(sel.apply(F[train]), rowvar=False)
    assert np.abs(R[np.triu_indices(3, 1)]).max() <= 0.95


def test_within_class_keeps_two_separators_of_tight_classes_and_still_drops_a_copy():
    """Two classes, u = label + e1 and v = label + e2 with independent noise: pooled r is high
    (both track the label), the within-class r (numpy.corrcoef of the residuals about the class
    means) is about 0; the copy w = 2 u - 1 is redundant under both."""
    rng = np.random.default_rng(7)
    y = np.repeat([0, 1], 200)
    u = 12.0 * y + rng.normal(size=y.size)  # pooled r(u, v) = 36 / 37 in expectation
    v = 12.0 * y + rng.normal(size=y.size) * 1.05
    F = np.stack([u, 2.0 * u - 1.0, v], axis=1)
    res = F - np.stack([F[y == c].mean(0) for c in (0, 1)])[y]
    assert abs(np.corrcoef(u, v)[0, 1]) > 0.95 and abs(np.corrcoef(res[:, 0], res[:, 2])[0, 1]) < 0.2
    ranking = rank_features(F, y, names=["u", "w", "v"], channels=["c"])
    within = select_features(ranking, k=2, redundancy="within_class", features=F, labels=y, max_correlation=0.95)
    first = ["u", "w", "v"][ranking.order[0]]
    assert first in ("u", "w")  # the copies tie; v separates a little less
    with pytest.raises(ValueError, match="only 1 candidate"):  # pooled: v is skipped as well
        select_features(ranking, k=2, redundancy="correlation", features=F, max_correlation=0.95)
    assert sorted(within.labels) == sorted([first, "v"])
    with pytest.raises(ValueError, match="within_class needs the 400 training labels"):
        select_features(ranking, k=2, redundancy="within_class", features=F)


def test_too_few_candidates_left_is_a_clear_error():
    F, y, names = _duplicated()
    ranking = rank_features(F, y, names=names, channels=["x"])
    with pytest.raises(ValueError, match=r"features.k=4: only 3 candidate\(s\) are left.*max_correlation=0.95"):
        select_features(ranking, k=4, redundancy="correlation", max_correlation=0.95, features=F)


@pytest.mark.parametrize("key, value, match", [
    ("max_correlation", 0.0, r"features.max_correlation=0.0: expected a number in \(0, 1\]"),
    ("max_correlation", 1.5, r"features.max_correlation=1.5: expected a number in \(0, 1\]"),
    ("max_correlation", "high", r"features.max_correlation='high': expected a number in \(0, 1\]"),
    ("redundancy", "mrmr", r"features.redundancy='mrmr': expected one of \['none', 'correlation', 'within_class'\]"),
])
def test_bad_settings_name_the_key_and_what_was_expected(key, value, match):
    with pytest.raises(ValueError, match=match):
        FeatureSettings.from_mapping({key: value})
    assert FeatureSettings.from_mapping({}).redundancy == "correlation"  # the documented default


def test_the_paper_setup_keeps_the_plain_top_k():
    from gearnet.config import compose

    assert compose(["data=simulated_ideal"]).features.redundancy == "none"
    assert compose([]).features.redundancy == "correlation"
    assert compose(["data=simulated_ideal", "features.redundancy=correlation"]).features.redundancy == "correlation"


def test_a_run_on_a_store_where_std_equals_rms_selects_only_one(tmp_path):
    """End to end: on zero-mean sine segments std and rms are the same number (r = 1 to 1e-6);
    the run keeps one of them and metrics.json records the largest |r| of the selected ones."""
    from gearnet.store import SignalStoreWriter
    from gearnet.training.experiment import run
    from tests.test_train import _cfg

    path = tmp_path / "sine.h5"
    rng = np.random.default_rng(1)
    t = np.arange(512) / 25600.0
    with SignalStoreWriter(path, fs_hz=25600.0, class_names=["healthy", "broken"], channel_names=["y1"],
                           segment_samples=512) as w:
        for c in range(2):
            for run_i in range(6):
                amp = (1.0 + 0.6 * c) * (1 + 0.05 * rng.standard_normal((5, 1, 1)))
                x = amp * np.sin(2 * np.pi * 400 * t + rng.uniform(0, 2 * np.pi, (5, 1, 1)))
                x = x + 0.02 * rng.standard_normal((5, 1, 512))
                w.append(x, label=c, fault=["healthy", "broken"][c], run_id=c * 6 + run_i, speed_rpm=1200.0,
                         load_nm=11.0)
    out = tmp_path / "run"
    cfg = _cfg(out, ["task=detection", "model=knn", "data=store", f"data.path={path}", "~logger"])
    metrics = run(cfg, out)
    chosen = {f["name"] for f in metrics["selected_features"]}
    assert not {"std", "rms"} <= chosen
    red = metrics["redundancy"]
    assert red["method"] == "correlation" and red["max_abs_r_selected"] <= 0.95
    rows = {r["name"]: r for r in csv.DictReader(open(out / "fisher_ranking.csv"))}
    kept = "std" if "std" in chosen else "rms"
    twin = "rms" if kept == "std" else "std"
    assert kept in chosen  # amplitude separates the classes: one of the twins is among the top 3
    assert rows[twin]["selected"] == "0"
    assert rows[twin]["note"].startswith("skipped: |r| = ")
    assert rows[twin]["note"].endswith(f"with {kept} (selected) > features.max_correlation = 0.95")
    assert {s["name"] for s in red["skipped"]} >= {twin}
    assert json.loads((out / "metrics.json").read_text())["redundancy"] == red


@pytest.mark.slow
def test_on_the_default_physics_no_two_selected_features_correlate_above_the_bound(tmp_path):
    """data=simulated (the default physics, debug=fast: 26 segments per class), k = 3: without the
    guard the top 3 hold a pair with |r| > 0.95 (std and rms); with it none, by numpy.corrcoef on
    the training split's indicators recomputed from split.json."""
    from gearnet.features import IndicatorSettings, compute_split_features
    from gearnet.features.indicators import INDICATORS
    from gearnet.store import SignalStore
    from gearnet.training.experiment import run
    from tests.test_train import _cfg

    base = [f"paths.data_dir={tmp_path / 'datasets'}", "model=knn", "~logger"]
    plain = run(_cfg(tmp_path / "none", [*base, "features.redundancy=none"]), tmp_path / "none")
    guarded = run(_cfg(tmp_path / "corr", base), tmp_path / "corr")
    store = SignalStore(guarded["store"])
    split = json.loads((tmp_path / "corr" / "split.json").read_text())
    F = compute_split_features(store, np.asarray(split["train"]), IndicatorSettings(), cache=False)[:, 0, :]

    def max_r(names):
        R = np.corrcoef(F[:, [INDICATORS.index(n) for n in names]], rowvar=False)
        return np.abs(R[np.triu_indices(len(names), 1)]).max()

    names_plain = [f["name"] for f in plain["selected_features"]]
    names_guarded = [f["name"] for f in guarded["selected_features"]]
    assert max_r(names_plain) > 0.95  # the guard has something to do on this data
    assert max_r(names_guarded) <= 0.95
    assert guarded["redundancy"]["max_abs_r_selected"] == pytest.approx(max_r(names_guarded), rel=1e-9)
