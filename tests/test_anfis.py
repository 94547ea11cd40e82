"""ANFISLayer, hybrid learning and the scikit-learn estimators."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch

from gearnet.models import ANFISClassifier, ANFISLayer, ANFISRegressor, HybridTrainer
from gearnet.models.anfis.hybrid import MatlabStepSize


def numpy_forward(X, centres, sigma, rule_mf, consequents):
    """Independent NumPy first-order Sugeno forward pass (product t-norm, weighted average)."""
    n_rules, n = rule_mf.shape
    w = np.ones((X.shape[0], n_rules))
    for r in range(n_rules):
        for i in range(n):
            j = rule_mf[r, i]
            w[:, r] *= np.exp(-0.5 * ((X[:, i] - centres[i, j]) / sigma[i, j]) ** 2)
    wbar = w / w.sum(axis=1, keepdims=True)
    Xt = np.column_stack([X, np.ones(len(X))])
    f = np.einsum("bk,ork->bor", Xt, consequents)
    return np.einsum("br,bor->bo", wbar, f)


def _random_layer(n_inputs=3, n_outputs=2, n_mfs=(2, 3, 2), seed=0):
    g = torch.Generator().manual_seed(seed)
    layer = ANFISLayer(n_inputs, n_outputs, n_mfs=list(n_mfs))
    with torch.no_grad():
        layer.centres.copy_(torch.randn(layer.centres.shape, generator=g, dtype=torch.float64))
        layer.log_sigma.copy_(0.3 * torch.randn(layer.log_sigma.shape, generator=g,
                                                dtype=torch.float64))
        layer.consequents.copy_(torch.randn(layer.consequents.shape, generator=g,
                                            dtype=torch.float64))
    return layer


def test_forward_matches_numpy_reimplementation():
    layer = _random_layer()
    X = np.random.default_rng(1).normal(size=(50, 3))
    out = layer(torch.tensor(X)).detach().numpy()
    ref = numpy_forward(X, layer.centres.detach().numpy(), np.exp(layer.log_sigma.detach().numpy()),
                        layer.rule_mf.numpy(), layer.consequents.detach().numpy())
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-10)


def test_grid_rule_base_is_every_mf_combination():
    layer = ANFISLayer(3, 1, n_mfs=[2, 3, 2])
    assert layer.n_rules == 12
    combos = {tuple(r) for r in layer.rule_mf.tolist()}
    assert combos == set(itertools.product(range(2), range(3), range(2)))


def test_firing_strengths_sum_to_one_and_extremes_stay_finite():
    layer = _random_layer()
    X = torch.tensor(np.random.default_rng(2).normal(size=(20, 3)))
    wbar = layer.firing(X)
    np.testing.assert_allclose(wbar.sum(1).detach().numpy(), 1.0, atol=1e-14)
    big = torch.tensor([[1e6, -1e6, 1e6], [-1e6, 1e6, 0.0]], dtype=torch.float64,
                       requires_grad=True)
    out = layer(big)
    out.sum().backward()
    assert torch.isfinite(out).all()
    assert torch.isfinite(big.grad).all()
    for p in layer.parameters():
        assert torch.isfinite(p.grad).all()
    # float32 too
    layer32 = ANFISLayer(3, 1, dtype=torch.float32)
    assert torch.isfinite(layer32(big.detach().float())).all()


def test_thirteen_inputs_cluster_rules_finite():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(200, 13))
    layer = ANFISLayer(13, 2, rules="cluster", n_rules=6).init_from_data(X)
    # far outside the data: every membership underflows in linear space (exp(-huge) = 0)
    Xt = torch.tensor(X * 50.0, requires_grad=True)
    wbar = layer.firing(Xt)
    np.testing.assert_allclose(wbar.sum(1).detach().numpy(), 1.0, atol=1e-12)
    out = layer(Xt)
    out.sum().backward()
    assert torch.isfinite(out).all() and torch.isfinite(Xt.grad).all()
    assert torch.isfinite(layer.centres.grad).all() and torch.isfinite(layer.log_sigma.grad).all()


def test_grid_init_crosses_at_half():
    X = np.column_stack([np.linspace(-2.0, 4.0, 7), np.linspace(0.0, 1.0, 7)])
    layer = ANFISLayer(2, 1, n_mfs=3).init_from_data(X)
    c = layer.centres.detach().numpy()
    s = np.exp(layer.log_sigma.detach().numpy())
    np.testing.assert_allclose(c[0], [-2.0, 1.0, 4.0])
    mid = 0.5 * (c[0, 0] + c[0, 1])
    np.testing.assert_allclose(np.exp(-0.5 * ((mid - c[0, 0]) / s[0, 0]) ** 2), 0.5, rtol=1e-12)
    np.testing.assert_allclose(s[1], 0.5 / (2 * math.sqrt(2 * math.log(2))), rtol=1e-12)


def test_one_rule_exact_linear_targets_to_machine_precision():
    rng = np.random.default_rng(4)
    X = rng.uniform(-3, 3, size=(40, 3))
    y = X @ np.array([1.5, -2.0, 0.25]) + 0.7
    layer = ANFISLayer(3, 1, n_mfs=1).init_from_data(X)
    tr = HybridTrainer(layer, ridge=0.0)
    rmse = tr.solve_consequents(torch.tensor(X), torch.tensor(y)[:, None])
    assert rmse < 1e-13
    np.testing.assert_allclose(layer.consequents.detach().numpy()[0, 0], [1.5, -2.0, 0.25, 0.7],
                               atol=1e-12)
    # the default tiny ridge stays at machine-precision level too
    tr2 = HybridTrainer(layer)
    assert tr2.solve_consequents(torch.tensor(X), torch.tensor(y)[:, None]) < 1e-8


def test_premise_gradient_matches_autograd():
    layer = _random_layer()
    rng = np.random.default_rng(5)
    X = torch.tensor(rng.normal(size=(30, 3)))
    Y = torch.tensor(rng.normal(size=(30, 2)))
    tr = HybridTrainer(layer)
    gc, gl = tr.premise_gradient(X, Y)
    layer.zero_grad()
    ((layer(X) - Y) ** 2).mean().backward()
    np.testing.assert_allclose(gc.numpy(), layer.centres.grad.numpy(), rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(gl.numpy(), layer.log_sigma.grad.numpy(), rtol=1e-9, atol=1e-13)


def test_matlab_step_rule_sequence():
    # MATLAB log pattern: 0.01 -> 0.011 after epoch 5 -> 0.0121 after epoch 9 on steady decrease
    rule = MatlabStepSize()
    steps = [rule.update(10.0 - k) for k in range(9)]
    assert steps[3] == pytest.approx(0.01)
    assert steps[4] == pytest.approx(0.011)
    assert steps[7] == pytest.approx(0.011)
    assert steps[8] == pytest.approx(0.0121)
    # up/down/up/down -> x 0.9
    rule = MatlabStepSize(step=0.016105)
    for e in [1.0, 2.0, 1.5, 2.5, 2.0]:
        k = rule.update(e)
    assert k == pytest.approx(0.016105 * 0.9)


def test_to_dict_round_trip_exact():
    layer = ANFISLayer(3, 2, rules="cluster", n_rules=4).init_from_data(
        np.random.default_rng(6).normal(size=(60, 3)))
    with torch.no_grad():
        layer.consequents.normal_()
    clone = ANFISLayer.from_dict(layer.to_dict())
    X = torch.tensor(np.random.default_rng(7).normal(size=(10, 3)))
    assert torch.equal(layer(X), clone(X))
    for k, v in layer.state_dict().items():
        assert torch.equal(v, clone.state_dict()[k])
    grid = _random_layer()
    assert torch.equal(grid(X), ANFISLayer.from_dict(grid.to_dict())(X))


def test_sinc_training_rmse_beats_best_peer():
    from gearnet.models.benchdata import sinc_grid

    X, z = sinc_grid()
    reg = ANFISRegressor(n_mfs=4, epochs=250, standardize=False).fit(X, z)
    rmse = float(np.sqrt(np.mean((reg.predict(X) - z) ** 2)))
    assert rmse < 0.0296  # xanfis, the best peer in ANFIS_PEERS.md
    assert rmse <= 0.010  # the reference calibration sketch


@pytest.mark.slow
def test_mackey_glass_test_rmse():
    from gearnet.models.benchdata import mackey_glass_pairs

    Xtr, ytr, Xte, yte = mackey_glass_pairs()
    reg = ANFISRegressor(n_mfs=2, epochs=500, standardize=False).fit(Xtr, ytr)
    rmse = float(np.sqrt(np.mean((reg.predict(Xte) - yte) ** 2)))
    assert rmse <= 0.0016
    assert rmse / yte.std() < 0.0072  # Jang's published model, NDEI


def test_mackey_glass_series_against_scipy_reference():
    """The method-of-steps series agrees with an independent fixed-step RK4 (dt 0.01, history by
    linear interpolation) over t <= 200, before chaos amplifies integrator differences."""
    from gearnet.models.benchdata import mackey_glass

    t, x = mackey_glass(t_end=200.0)
    dt, tau = 0.01, 17.0
    lag = int(round(tau / dt))
    n = int(200 / dt)
    xs = np.zeros(n + 1)
    xs[0] = 1.2

    def delayed(k):  # x at step k - lag (0 before t = 0)
        j = k - lag
        return xs[j] if j >= 0 else 0.0

    def f(xv, xd):
        return 0.2 * xd / (1 + xd**10) - 0.1 * xv

    for k in range(n):
        if k < lag:  # the whole step sees t - tau < 0, where x = 0 (jump to 1.2 at t = 0)
            xd0 = xd1 = xdh = 0.0
        else:
            xd0, xd1 = delayed(k), delayed(k + 1)
            xdh = 0.5 * (xd0 + xd1)
        k1 = f(xs[k], xd0)
        k2 = f(xs[k] + 0.5 * dt * k1, xdh)
        k3 = f(xs[k] + 0.5 * dt * k2, xdh)
        k4 = f(xs[k] + dt * k3, xd1)
        xs[k + 1] = xs[k] + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(x, xs[:: int(1 / dt)], atol=2e-4)


def test_iris_classification_head():
    from sklearn.datasets import load_iris
    from sklearn.model_selection import train_test_split

    X, y = load_iris(return_X_y=True)
    Xtr, Xte, ytr, yte = train_test_split(X, y, test_size=0.2, stratify=y, random_state=0)
    clf = ANFISClassifier(n_mfs=2, epochs=200).fit(Xtr, ytr)
    assert clf.layer_.n_outputs == 3
    assert clf.score(Xte, yte) >= 29 / 30  # 0.967: at most one of 30 test samples wrong
    proba = clf.predict_proba(Xte)
    np.testing.assert_allclose(proba.sum(1), 1.0, atol=1e-12)
    assert np.array_equal(clf.classes_[proba.argmax(1)], clf.predict(Xte))


def _gearbox_like(seed=0, n=300):
    """Two classes separated by rms; std is rms up to 1e-8 relative noise (the gearbox case)."""
    rng = np.random.default_rng(seed)
    y = np.repeat([0, 1], n // 2)
    rms = np.where(y == 0, rng.uniform(0.8, 1.2, n), rng.uniform(1.8, 2.4, n))  # separable
    std = rms * (1 + 1e-8 * rng.normal(size=n))
    kurt = rng.normal(3.0, 0.3, n)
    return np.column_stack([rms, std, kurt]), y


@pytest.mark.parametrize("output", ["classification", "regression"])
def test_duplicate_feature_robust_and_reproducible(output):
    X, y = _gearbox_like()
    Xte, yte = _gearbox_like(seed=1)
    preds, probs = [], []
    old = torch.get_num_threads()
    try:
        for threads in (1, 2, 1):
            torch.set_num_threads(threads)
            clf = ANFISClassifier(n_mfs=3, epochs=60, output=output).fit(X, y)
            assert clf.score(X, y) == 1.0
            assert clf.score(Xte, yte) == 1.0
            preds.append(clf.predict(Xte))
            probs.append(clf.predict_proba(Xte))
    finally:
        torch.set_num_threads(old)
    for p, q in zip(preds[1:], probs[1:], strict=True):
        assert np.array_equal(p, preds[0])
        np.testing.assert_allclose(q, probs[0], atol=1e-9)
    np.testing.assert_array_equal(probs[2], probs[0])  # same thread count: bit-identical


def test_regression_output_mode_uses_paper_codes():
    X, y = _gearbox_like()
    clf = ANFISClassifier(n_mfs=2, epochs=20, output="regression").fit(X, y)
    assert clf.codes_ == [2.0, 10.0]
    raw = clf._raw(X).numpy()[:, 0]
    np.testing.assert_array_equal(clf.predict(X), np.where(raw < 6.0, 0, 1))


def test_gradient_learning_fits_separable_problem():
    X, y = _gearbox_like()
    clf = ANFISClassifier(n_mfs=2, epochs=30, learning="gradient", lr=0.05).fit(X, y)
    assert clf.score(X, y) >= 0.99


def test_cluster_rules_fcm_and_kmeans():
    X, y = _gearbox_like()
    for method in ("kmeans", "fcm"):
        clf = ANFISClassifier(rules="cluster", n_rules=4, cluster_method=method, epochs=20)
        assert clf.fit(X, y).score(X, y) == 1.0
        assert clf.layer_.n_rules == 4


# ---------------------------------------------------------------- bad input
def test_bad_inputs_raise_clear_errors():
    X, y = _gearbox_like(n=40)
    Xn = X.copy()
    Xn[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        ANFISClassifier(epochs=2).fit(Xn, y)
    Xi = X.copy()
    Xi[0, 0] = np.inf
    with pytest.raises(ValueError, match="infinity|inf"):
        ANFISClassifier(epochs=2).fit(Xi, y)
    with pytest.raises(ValueError, match="single class"):
        ANFISClassifier(epochs=2).fit(X, np.zeros(len(y)))
    with pytest.raises(ValueError, match=r"under-determined.*ridge"):
        ANFISClassifier(n_mfs=3, epochs=2, ridge=0.0).fit(X[:20], y[:20] * 0 + np.arange(20) % 2)
    with pytest.raises(ValueError, match=r"under-determined.*ridge"):  # ridge=0: refused, as asked
        ANFISRegressor(n_mfs=3, epochs=2, ridge=0.0).fit(X[:20], np.arange(20.0))
    # an explicit ridge makes it solvable (the defaults too: test_anfis_ridge.py)
    ANFISClassifier(n_mfs=3, epochs=2, ridge=1e-2).fit(X[:20], np.arange(20) % 2)
    with pytest.raises(ValueError, match=r"8192 rules.*rules='cluster'"):
        ANFISLayer(13, 1, n_mfs=2)
    clf = ANFISClassifier(epochs=2).fit(X, y)
    with pytest.raises(ValueError, match="3 features"):
        clf.predict(X[:, :2])
    with pytest.raises(ValueError, match="x: got shape"):
        clf.layer_(torch.zeros(4, 5, dtype=torch.float64))
    with pytest.raises(ValueError, match="class_codes"):
        ANFISClassifier(output="regression", class_codes=[1, 2, 3], epochs=2).fit(X, y)
    with pytest.raises(ValueError, match="rules"):
        ANFISLayer(2, 1, rules="random")
    with pytest.raises(ValueError, match="learning"):
        ANFISClassifier(learning="sgd").fit(X, y)


def test_sklearn_check_estimator_on_the_defaults():
    """scikit-learn's own estimator checks on the estimators as a user creates them (issue 23
    item 20: ``ANFISRegressor()`` failed 23 of 53 checks, ``ANFISClassifier()`` 1 of 55: the
    regressor refused the checks' 10-30 samples as under-determined, and 10 inputs x 2 MFs made
    a 1024-rule grid over ``max_rules``).  We skip no check ourselves; scikit-learn itself skips
    ``check_array_api_input`` (needs SCIPY_ARRAY_API=1) and ``check_*_data_not_an_array`` (needs
    pandas, not a gearnet dependency)."""
    from sklearn.utils.estimator_checks import check_estimator

    check_estimator(ANFISClassifier())
    check_estimator(ANFISRegressor())


def test_auto_rules_take_the_grid_while_it_fits_and_clusters_beyond():
    """Issue 23 item 20: ``rules="auto"`` (the default) is the grid partition up to ``max_rules``
    rules and one rule per k-means cluster beyond, as MATLAB's genfis does for many inputs."""
    from gearnet.models.estimators import default_cluster_rules, resolve_rules

    assert resolve_rules("auto", 2, 9, 512) == "grid"      # 2^9 = 512 rules: fits
    assert resolve_rules("auto", 2, 10, 512) == "cluster"  # 2^10 = 1024: over the limit
    assert resolve_rules("auto", [3, 3, 2], 3, 17) == "cluster" and resolve_rules("auto", [3, 3, 2], 3, 18) == "grid"
    assert resolve_rules("grid", 2, 10, 512) == "grid"  # an explicit choice is kept (and refused later)
    with pytest.raises(ValueError, match="rules"):
        resolve_rules("random", 2, 3, 512)
    rng = np.random.default_rng(0)
    X = rng.normal(size=(120, 10))
    y = (X[:, 0] + X[:, 1] > 0).astype(int)
    clf = ANFISClassifier(epochs=3).fit(X, y)
    assert clf.rules_ == "cluster" and clf.layer_.n_rules == default_cluster_rules(120, 10) == 5
    small = ANFISClassifier(epochs=3).fit(X[:, :3], y)
    assert small.rules_ == "grid" and small.layer_.n_rules == 8
    with pytest.raises(ValueError, match="over the limit max_rules=512"):
        ANFISClassifier(rules="grid", epochs=3).fit(X, y)
