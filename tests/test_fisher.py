"""Fisher criterion (paper Eq. 48/49 pairwise form, classic Fisher score), ranking and selection."""

from __future__ import annotations

import csv
import itertools
import logging

import numpy as np
import pytest
import scipy.stats
from matplotlib.figure import Figure

from gearnet.features import INDICATORS, fisher_scores, plot_ranking, rank_features, select_features

Y = np.array([0, 0, 0, 1, 1, 1, 2, 2])
HAND = np.column_stack([
    [1, 2, 3, 4, 5, 6, 7, 9],          # a
    [1, 1, 1, 1, 1, 1, 3, 3],          # b
    [5, 5, 5, 5, 5, 5, 5, 5],          # c
    [0, 2, 4, 1, 3, 5, 2, 4],          # d
    [8, 11, 14, 17, 20, 23, 26, 32],   # e = 3 a + 5
]).astype(float)


def test_hand_worked_three_class_example():
    """Classes 0, 1, 2 have 3, 3, 2 samples.  S = scatter = sum (x - m)^2 (= N sigma^2, biased).

    a: m = (2, 5, 8), S = (2, 2, 2):  J = 9/4 + 36/4 + 9/4 = 13.5
    b: m = (1, 1, 3), S = (0, 0, 0):  (0,1) 0/0 -> 0, (0,2) 4/0 -> inf, (1,2) inf:  J = inf
    c: constant everywhere: every term 0/0 -> J = 0
    d: m = (2, 3, 3), S = (8, 8, 2):  J = 1/16 + 1/10 + 0/10 = 0.1625
    e = 3a + 5: J = 13.5 exactly (affine invariance), ties with a and ranks after it.
    Ranking: b, a, e, d, c.  JN: b (the only infinite score) gets 100 %, the others 0 %.
    Without b: sum J = 27.1625, JN_a = 100 * 13.5 / 27.1625 = 49.70087...%.
    Fisher score of a: m = 37/8, between = 3(2-37/8)^2 + 3(5-37/8)^2 + 2(8-37/8)^2 = 43.875,
    within = 6, F = 7.3125; of d: m = 21/8, between = 3(5/8)^2 + 3(3/8)^2 + 2(3/8)^2 = 1.875,
    within = 18, F = 0.1041666...
    """
    J = fisher_scores(HAND, Y)
    np.testing.assert_array_equal(J, [13.5, np.inf, 0.0, 0.1625, 13.5])
    r = rank_features(HAND, Y, names=list("abcde"), channels=["x"])
    assert [row.name for row in r.table] == ["b", "a", "e", "d", "c"]
    assert [row.rank for row in r.table] == [1, 2, 3, 4, 5]
    np.testing.assert_array_equal([row.JN for row in r.table], [100, 0, 0, 0, 0])
    r2 = rank_features(HAND[:, [0, 2, 3, 4]], Y, names=list("acde"), channels=["x"])
    jn = {row.name: row.JN for row in r2.table}
    assert jn["a"] == pytest.approx(100 * 13.5 / 27.1625, rel=1e-12) == pytest.approx(49.70087436, rel=1e-9)
    assert jn["d"] == pytest.approx(100 * 0.1625 / 27.1625, rel=1e-12)
    assert sum(jn.values()) == pytest.approx(100.0)
    F = fisher_scores(HAND, Y, criterion="fisher_score")
    assert F[0] == pytest.approx(7.3125, rel=1e-12)
    assert F[1] == np.inf and F[2] == 0.0
    assert F[3] == pytest.approx(1.875 / 18, rel=1e-12)
    assert F[4] == pytest.approx(7.3125, rel=1e-12)


def _scipy_pairwise(F, y):
    """J from scipy's one-way ANOVA per class pair: F_ij = B_ij / (W_ij / (n_i + n_j - 2)),
    B_ij = n_i n_j / (n_i + n_j) (m_i - m_j)^2, W_ij = S_i + S_j, hence
    J_ij = F_ij (n_i + n_j) / (n_i n_j (n_i + n_j - 2))."""
    classes = np.unique(y)
    J = np.zeros(F.shape[1])
    for i, j in itertools.combinations(classes, 2):
        a, b = F[y == i], F[y == j]
        ni, nj = len(a), len(b)
        f = scipy.stats.f_oneway(a, b).statistic
        J += f * (ni + nj) / (ni * nj * (ni + nj - 2))
    return J


def test_matches_scipy_anova_computation():
    rng = np.random.default_rng(0)
    y = np.repeat([0, 1, 2, 3], [30, 25, 40, 35])
    F = rng.standard_normal((y.size, 6)) + y[:, None] * rng.uniform(0, 1, 6)
    np.testing.assert_allclose(fisher_scores(F, y), _scipy_pairwise(F, y), rtol=1e-10)
    k, n = 4, y.size
    anova = scipy.stats.f_oneway(*[F[y == c] for c in range(k)]).statistic
    np.testing.assert_allclose(fisher_scores(F, y, "fisher_score"), anova * (k - 1) / (n - k), rtol=1e-10)


def test_two_classes_criteria_agree_up_to_constant():
    """M = 2: F = n1 n2 / (n1 + n2) * J (METHOD_FACTS 2.3), so rankings and JN are identical."""
    rng = np.random.default_rng(1)
    y = np.repeat([0, 1], [40, 160])
    F = rng.standard_normal((200, 13)) + y[:, None] * rng.uniform(0, 2, 13)
    J, Fs = fisher_scores(F, y), fisher_scores(F, y, "fisher_score")
    np.testing.assert_allclose(Fs, 40 * 160 / 200 * J, rtol=1e-10)
    r1, r2 = rank_features(F, y), rank_features(F, y, criterion="fisher_score")
    np.testing.assert_array_equal(r1.order, r2.order)
    np.testing.assert_allclose(r1.jn_percent, r2.jn_percent, rtol=1e-10)


@pytest.mark.parametrize("criterion", ["pairwise", "fisher_score"])
def test_invariant_to_rescaling_and_shift(criterion):
    rng = np.random.default_rng(2)
    y = rng.integers(0, 3, 300)
    F = rng.standard_normal((300, 13)) * rng.uniform(0.1, 10, 13) + y[:, None] * rng.uniform(0, 1, 13)
    a = rng.uniform(0.01, 100, 13) * rng.choice([-1, 1], 13)
    b = rng.uniform(-50, 50, 13)
    J1 = fisher_scores(F, y, criterion)
    J2 = fisher_scores(F * a + b, y, criterion)
    np.testing.assert_allclose(J2, J1, rtol=1e-9)
    np.testing.assert_array_equal(rank_features(F, y, criterion=criterion).order,
                                  rank_features(F * a + b, y, criterion=criterion).order)


def test_three_d_input_layout_and_channels():
    rng = np.random.default_rng(4)
    y = np.repeat([0, 1], 20)
    F3 = rng.standard_normal((40, 2, 13))
    F3[:, 1, 3] += 5 * y  # channel "b", rms: the best
    r = rank_features(F3, y, channels=["a", "b"])
    best = r.table[0]
    assert (best.channel, best.name, best.index) == ("b", "rms", 13 + 3)
    np.testing.assert_array_equal(r.scores, fisher_scores(F3.reshape(40, 26), y))


def test_csv_and_plot(tmp_path):
    r = rank_features(HAND, Y, names=list("abcde"), channels=["x"])
    path = tmp_path / "fisher.csv"
    r.to_csv(path)
    rows = list(csv.DictReader(open(path)))
    assert [row["name"] for row in rows] == ["b", "a", "e", "d", "c"]
    assert float(rows[0]["J"]) == np.inf and float(rows[1]["J"]) == 13.5
    assert float(rows[0]["JN_percent"]) == 100.0
    fig = plot_ranking(r)
    assert isinstance(fig, Figure)
    heights = [p.get_height() for p in fig.axes[0].patches]
    assert heights == [100.0, 0.0, 0.0, 0.0, 0.0]
    assert len(plot_ranking(r, top=2).axes[0].patches) == 2


def test_infinite_score_logs_warning(caplog):
    with caplog.at_level(logging.WARNING):
        rank_features(HAND, Y, names=list("abcde"), channels=["x"])
    assert "infinite Fisher score" in caplog.text


def test_bad_input():
    with pytest.raises(ValueError, match="at least 2 classes"):
        fisher_scores(HAND, np.zeros(8))
    bad = HAND.copy()
    bad[2, 3] = np.nan
    with pytest.raises(ValueError, match=r"column\(s\) \[3\]"):
        fisher_scores(bad, Y)
    with pytest.raises(ValueError, match="criterion must be one of"):
        fisher_scores(HAND, Y, criterion="mutual_info")
    with pytest.raises(ValueError, match="y must have shape"):
        fisher_scores(HAND, Y[:-1])
    with pytest.raises(ValueError, match="channel"):
        rank_features(np.zeros((8, 2, 13)) + Y[:, None, None], Y, channels=["only_one"])


# ---------------------------------------------------------------- selection (features.k/names/channels)

def _ranking_two_channels():
    rng = np.random.default_rng(7)
    y = np.repeat([0, 1, 2], 30)
    F = rng.standard_normal((90, 2, 13))
    F[:, 0, 4] += 3 * y   # a1:kurtosis, best
    F[:, 1, 3] += 2 * y   # a2:rms, second
    F[:, 0, 0] += 1 * y   # a1:mean, third
    return rank_features(F, y, channels=["a1", "a2"]), F


def test_select_top_k_and_channels():
    r, F = _ranking_two_channels()
    sel = select_features(r, k=3)
    assert sel.labels == ["a1:mean", "a1:kurtosis", "a2:rms"]  # candidate order
    assert sel.mask.shape == (2, 13) and len(sel) == 3
    np.testing.assert_array_equal(sel.apply(F), F.reshape(90, 26)[:, [0, 4, 16]])
    only_a2 = select_features(r, k=2, channels=["a2"])
    assert only_a2.labels[0] == "a2:rms" and all(lbl.startswith("a2:") for lbl in only_a2.labels)
    assert select_features(r, k=26).mask.all()


def test_select_explicit_names():
    r, _ = _ranking_two_channels()
    sel = select_features(r, names=["rms", "a1:sr"], k=99)  # names override k
    assert sel.labels == ["a1:rms", "a1:sr", "a2:rms"]
    sel1 = select_features(None, names=["sr", "rms", "crest_factor"], channel_names=["acc"])
    assert sel1.labels == ["rms", "crest_factor", "sr"]


def test_selection_errors_list_valid_values():
    r, _ = _ranking_two_channels()
    with pytest.raises(ValueError, match=r"in \[1, 26\]"):
        select_features(r, k=0)
    with pytest.raises(ValueError, match=r"in \[1, 26\]"):
        select_features(r, k=27)
    with pytest.raises(ValueError, match=r"in \[1, 13\]"):
        select_features(r, k=14, channels=["a1"])
    with pytest.raises(ValueError, match="valid names: \\['mean', 'std'"):
        select_features(r, names=["rmss"])
    with pytest.raises(ValueError, match=r"valid channels: \['a1', 'a2'\]"):
        select_features(r, k=2, channels=["a3"])
    with pytest.raises(ValueError, match=r"valid channels"):
        select_features(r, names=["a3:rms"])
    with pytest.raises(ValueError) as err:
        select_features(r, names=["a1:nope"])
    assert str(list(INDICATORS)) in str(err.value)  # the full list of valid names
