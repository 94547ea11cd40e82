"""ANFIS with a ridge solves problems with fewer samples than consequent parameters (issue 13 item 14).

Defect covered: ``ANFISClassifier(n_mfs=2).fit(iris_half)`` (75 samples, 4 inputs: 16 rules x 5 =
80 consequent parameters per output) was refused as "under-determined", although its default
ridge of 0.1 makes the least-squares step well posed.
"""

from __future__ import annotations

import numpy as np
from sklearn.datasets import load_iris

from gearnet.models import ANFISClassifier, ANFISRegressor


def _numpy_design(layer, Xs: np.ndarray) -> np.ndarray:
    """First-order Sugeno regressors Phi [B, R*(n+1)] (rule-major) from the layer's premises."""
    c = layer.centres.detach().numpy()
    sig = np.exp(layer.log_sigma.detach().numpy())
    rule_mf = layer.rule_mf.numpy()
    n = Xs.shape[1]
    mu = np.exp(-0.5 * ((Xs[:, :, None] - c[None]) / sig[None]) ** 2)  # [B, n, M]
    w = np.prod([mu[:, i, rule_mf[:, i]] for i in range(n)], axis=0)  # [B, R]
    wbar = w / w.sum(1, keepdims=True)
    xt = np.concatenate([Xs, np.ones((Xs.shape[0], 1))], 1)
    return (wbar[:, :, None] * xt[:, None, :]).reshape(Xs.shape[0], -1)


def test_default_ridge_solves_iris_half_like_numpy_ridge():
    iris = load_iris()
    X, y = iris.data[::2], iris.target[::2]
    assert X.shape == (75, 4)
    clf = ANFISClassifier(n_mfs=2, epochs=3).fit(X, y)
    layer = clf.layer_
    assert layer.n_rules * (4 + 1) == 80 > 75  # under-determined without the ridge
    Xs = (X - clf.mean_) / clf.scale_
    phi = _numpy_design(layer, Xs)
    Y = np.eye(3)[y]  # one-hot targets of the classification output
    G = phi.T @ phi
    theta = np.linalg.solve(G + np.diag(0.1 * np.diag(G)), phi.T @ Y)  # ridge lambda_j = 0.1 G_jj
    got = layer.consequents.detach().numpy()  # [O, R, n+1]
    ref = theta.T.reshape(3, layer.n_rules, 5)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-8 * np.abs(ref).max())
    # and it is a usable classifier on the other half
    assert (clf.predict(iris.data[1::2]) == iris.target[1::2]).mean() > 0.85


def _consequents_vs_numpy_ridge(reg, X, y, ridge):
    phi = _numpy_design(reg.layer_, (X - reg.mean_) / reg.scale_)
    G = phi.T @ phi
    theta = np.linalg.solve(G + np.diag(ridge * np.diag(G)), phi.T @ y[:, None])  # lambda_j = ridge G_jj
    got = reg.layer_.consequents.detach().numpy().reshape(-1)
    np.testing.assert_allclose(got, theta.ravel(), rtol=0, atol=1e-6 * np.abs(theta).max())


def test_regressor_default_solves_small_data_with_a_small_ridge_and_leaves_determined_fits_exact():
    """Issue 23 item 20: ``ANFISRegressor()`` refused fits with fewer samples than consequent
    parameters (its default ridge was the numerical 1e-10).  Now such a fit is the ridge solution
    with lambda_j = 1e-3 G_jj (numpy reference), while a determined fit keeps Jang's plain least
    squares (ridge 1e-10), on which the regression benchmarks rest."""
    rng = np.random.default_rng(3)
    X = rng.normal(size=(60, 3))
    y = np.sin(X[:, 0]) + 0.5 * X[:, 1]
    small = ANFISRegressor(n_mfs=2, epochs=3).fit(X[:20], y[:20])  # 8 rules x 4 = 32 parameters > 20
    assert small.layer_.n_consequent_params == 32
    _consequents_vs_numpy_ridge(small, X[:20], y[:20], 1e-3)
    determined = ANFISRegressor(n_mfs=2, epochs=3).fit(X, y)  # 60 samples >= 32
    _consequents_vs_numpy_ridge(determined, X, y, 1e-10)
