"""gearnet.monitoring.oneclass: Hotelling T^2 against SciPy, its limits against the F distribution and
MONITORING_FACTS §7.4, the thresholds' false-alarm rates against the binomial law."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats
from scipy.spatial.distance import mahalanobis

from gearnet.monitoring.oneclass import (
    HotellingT2,
    min_scores_for_rate,
    phase2_limit,
    threshold_at_rate,
    threshold_wilson_hilferty,
)


def _healthy(n: int, p: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(p, p)) + 2 * np.eye(p)
    return rng.normal(size=(n, p)) @ a.T + rng.normal(size=p)


def test_t2_is_scipy_squared_mahalanobis():
    x = _healthy(60, 4)
    model = HotellingT2().fit(x)
    vi = np.linalg.inv(np.cov(x, rowvar=False))
    new = _healthy(10, 4, seed=1)
    want = [mahalanobis(r, x.mean(axis=0), vi) ** 2 for r in new]
    np.testing.assert_allclose(model.score(new), want, rtol=1e-10)


def test_ledoit_wolf_is_sklearns_precision():
    from sklearn.covariance import LedoitWolf

    x = _healthy(15, 10)  # n close to p
    model = HotellingT2("ledoit_wolf").fit(x)
    lw = LedoitWolf().fit(x)
    d = x[:3] - x.mean(axis=0)
    np.testing.assert_allclose(model.score(x[:3]), np.einsum("ij,jk,ik->i", d, lw.precision_, d), rtol=1e-8)
    assert 0 < model.shrinkage_coefficient_ < 1


@pytest.mark.parametrize(("p", "n", "alpha", "table"), [(2, 30, 0.01, 11.7), (8, 100, 0.01, 23.6),
                                                       (4, 30, 0.001, 29.5), (2, 100, 0.01, 9.9)])
def test_phase2_limit_matches_f_and_the_table(p, n, alpha, table):
    model = HotellingT2().fit(_healthy(n, p))
    got = model.phase2_limit(alpha)
    want = p * (n + 1) * (n - 1) / (n * (n - p)) * stats.f.ppf(1 - alpha, p, n - p)
    assert got == pytest.approx(want, rel=1e-12)
    assert round(got, 1) == table  # MONITORING_FACTS §7.4
    assert model.chi2_limit(alpha) == pytest.approx(stats.chi2.ppf(1 - alpha, p))


def test_phase2_limit_false_alarm_rate_is_binomial():
    # each trial: a fresh Gaussian reference of n rows and one new row; P(T^2 > limit) = alpha exactly
    rng = np.random.default_rng(3)
    p, n, alpha, trials = 3, 25, 0.05, 3000
    limit = phase2_limit(p, n, alpha)
    hits = 0
    for _ in range(trials):
        x = rng.normal(size=(n + 1, p))
        hits += int(HotellingT2().fit(x[:n]).score(x[n:])[0] > limit)
    lo, hi = stats.binom.interval(0.999, trials, alpha)
    assert lo <= hits <= hi


def test_empirical_threshold_false_alarm_rate_is_binomial():
    # m = 99 held-out scores at rate 0.01: the largest; a fresh score exceeds it with probability 1/100
    rng = np.random.default_rng(4)
    trials, m, rate = 20000, 99, 0.01
    s = rng.chisquare(5, size=(trials, m + 1))
    thr = np.array([threshold_at_rate(row[:m], rate) for row in s])
    hits = int((s[:, m] > thr).sum())
    lo, hi = stats.binom.interval(0.999, trials, rate)
    assert lo <= hits <= hi


def test_t2_then_threshold_on_fresh_gaussian_rows():
    # fit on 200 rows, threshold on 400 held-out rows at 5 %, flag 20000 fresh rows: the fresh rate is
    # the threshold's conditional rate, Beta-distributed around <= 5 % (sd ~ 1.1 %): within 4 sd
    rng = np.random.default_rng(5)
    p = 4
    fit, held, fresh = (rng.normal(size=(k, p)) for k in (200, 400, 20000))
    model = HotellingT2().fit(fit)
    thr = threshold_at_rate(model.score(held), 0.05)
    rate = float((model.score(fresh) > thr).mean())
    sd = np.sqrt(0.05 * 0.95 / 400)
    assert abs(rate - 0.05) < 4 * sd


def test_wilson_hilferty_rate_on_normal_cube_roots():
    # cube roots exactly normal: the prediction limit is exact, P(fresh > threshold) = rate
    rng = np.random.default_rng(6)
    trials, m, rate = 5000, 20, 0.05
    c = 6.0 + rng.normal(size=(trials, m + 1))  # never below 0 here (6 sd)
    s = c ** 3
    thr = np.array([threshold_wilson_hilferty(row[:m], rate) for row in s])
    hits = int((s[:, m] > thr).sum())
    lo, hi = stats.binom.interval(0.999, trials, rate)
    assert lo <= hits <= hi


def test_t2_is_invariant_to_affine_maps():
    x = _healthy(80, 5)
    new = _healthy(20, 5, seed=2) * 1.5
    rng = np.random.default_rng(7)
    a = rng.normal(size=(5, 5)) + 3 * np.eye(5)
    b = rng.normal(size=5) * 100
    s0 = HotellingT2().fit(x).score(new)
    s1 = HotellingT2().fit(x @ a.T + b).score(new @ a.T + b)
    np.testing.assert_allclose(s1, s0, rtol=1e-8)


def test_round_trip_through_plain_values():
    import json

    model = HotellingT2("ledoit_wolf").fit(_healthy(40, 3))
    state = json.loads(json.dumps(model.to_dict()))  # plain lists and numbers only
    back = HotellingT2.from_dict(state)
    x = _healthy(5, 3, seed=9)
    np.testing.assert_array_equal(back.score(x), model.score(x))
    assert back.n_ == 40


def test_min_scores():
    assert min_scores_for_rate(0.01) == 99
    assert min_scores_for_rate(0.05) == 19
    # the rule's k-th smallest against numpy's inverted-CDF quantile at (1 - rate)(m + 1) / m
    s = np.random.default_rng(8).normal(size=250)
    k = int(np.ceil(0.95 * 251))
    assert threshold_at_rate(s, 0.05) == np.quantile(s, k / 250, method="inverted_cdf")


@pytest.mark.parametrize(("call", "match"), [
    (lambda: threshold_at_rate(np.ones(200), 1.5), r"rate=1\.5"),
    (lambda: threshold_at_rate(np.ones(200), 0.0), r"rate=0\.0"),
    (lambda: threshold_at_rate(np.arange(50.0), 0.01), r"50 held-out .* at least 99"),
    (lambda: threshold_at_rate([np.nan, 1.0], 0.5), "finite"),
    (lambda: HotellingT2("shrunk"), "shrinkage='shrunk'"),
    (lambda: HotellingT2().fit(np.ones((10, 3))), "rank 0 < 3"),
    (lambda: HotellingT2().fit(np.ones(10)), "2-D"),
    (lambda: HotellingT2().fit(np.random.default_rng(0).normal(size=(3, 5))), "rank 2 < 5"),
    (lambda: HotellingT2("ledoit_wolf").fit(_healthy(4, 6)).phase2_limit(0.01), "n=4 .* p=6"),
    (lambda: HotellingT2().fit(_healthy(30, 2)).score(np.ones((2, 3))), "3 features, .* fitted on 2"),
    (lambda: HotellingT2().score(np.ones((2, 3))), "not fitted"),
    (lambda: HotellingT2.from_dict({"kind": "hotelling", "mean": [0, 0], "precision": [[1]], "n": 5}), "shapes"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()
