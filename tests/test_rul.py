"""Exponential degradation RUL model (gearnet.monitoring.rul) against independent references.

The posterior is checked against Gaussian conditioning on the joint (prior, observation)
distribution and against the stacked least-squares system of prior pseudo-observations, not
against the information-form formula the module uses; crossing times against the closed-form
solution of phi + theta exp(beta t) = D and against scipy.stats.norm quantiles.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from gearnet.monitoring.rul import NOISE_VAR_FLOOR, ExponentialDegradation

PHI = 0.5
PRIOR_MEAN = np.array([-1.0, 0.02])
PRIOR_COV = np.array([[0.09, -0.0009], [-0.0009, 2.5e-5]])  # correlation -0.6
NOISE = 0.01


def _model() -> ExponentialDegradation:
    return ExponentialDegradation(phi=PHI, posterior_mean=PRIOR_MEAN, posterior_cov=PRIOR_COV, noise_var=NOISE)


def _unit_data(n: int = 12, seed: int = 1):
    rng = np.random.default_rng(seed)
    t = np.sort(rng.uniform(0.0, 150.0, n))
    eps = rng.normal(0.0, math.sqrt(NOISE), n)
    s = PHI + math.exp(-0.8) * np.exp(0.025 * t + eps - NOISE / 2)
    return t, s


# ---------------------------------------------------------------- (a) posterior = closed form


def test_posterior_equals_gaussian_conditioning():
    # joint Gaussian of w = (ln theta, beta) and L = X w + eps: condition L on its observed value
    t, s = _unit_data()
    labels = np.log(s - PHI) + NOISE / 2  # the model's linear-Gaussian label
    x = np.column_stack([np.ones_like(t), t])
    cov_ll = x @ PRIOR_COV @ x.T + NOISE * np.eye(t.size)
    cov_wl = PRIOR_COV @ x.T
    gain = np.linalg.solve(cov_ll, cov_wl.T).T
    mean_ref = PRIOR_MEAN + gain @ (labels - x @ PRIOR_MEAN)
    cov_ref = PRIOR_COV - gain @ cov_wl.T
    post = _model().update(t, s)
    np.testing.assert_allclose(post.posterior_mean, mean_ref, rtol=1e-9)
    np.testing.assert_allclose(post.posterior_cov, cov_ref, rtol=1e-7, atol=1e-16)
    assert post.noise_var == NOISE and post.phi == PHI


def test_posterior_mean_equals_stacked_least_squares():
    # MAP = least squares on [prior pseudo-observations; data], each row whitened
    t, s = _unit_data(seed=7)
    labels = np.log(s - PHI) + NOISE / 2
    r = np.linalg.cholesky(PRIOR_COV)
    a = np.vstack([np.linalg.inv(r), np.column_stack([np.ones_like(t), t]) / math.sqrt(NOISE)])
    b = np.concatenate([np.linalg.solve(r, PRIOR_MEAN), labels / math.sqrt(NOISE)])
    w_ls, *_ = np.linalg.lstsq(a, b, rcond=None)
    np.testing.assert_allclose(_model().update(t, s).posterior_mean, w_ls, rtol=1e-9)


def test_posterior_mean_maximises_the_log_posterior():
    # scipy.stats densities: the posterior mean is the mode, so nudging it lowers the log posterior
    t, s = _unit_data(seed=11)
    labels = np.log(s - PHI) + NOISE / 2

    def log_post(w):
        return (stats.multivariate_normal(PRIOR_MEAN, PRIOR_COV).logpdf(w)
                + stats.norm(w[0] + w[1] * t, math.sqrt(NOISE)).logpdf(labels).sum())

    w = _model().update(t, s).posterior_mean
    best = log_post(w)
    for dw in ([1e-3, 0], [-1e-3, 0], [0, 1e-5], [0, -1e-5], [1e-3, -1e-5]):
        assert log_post(w + np.array(dw)) < best


# ---------------------------------------------------------------- (b) sequential == batch


def test_sequential_update_equals_batch():
    t, s = _unit_data(n=9, seed=3)
    batch = _model().update(t, s)
    seq = _model()
    for ti, si in zip(t, s, strict=True):
        seq = seq.update([ti], [si])
    np.testing.assert_allclose(seq.posterior_mean, batch.posterior_mean, rtol=1e-10)
    np.testing.assert_allclose(seq.posterior_cov, batch.posterior_cov, rtol=1e-8, atol=1e-18)
    halves = _model().update(t[:4], s[:4]).update(t[4:], s[4:])
    np.testing.assert_allclose(halves.posterior_mean, batch.posterior_mean, rtol=1e-10)


def test_update_returns_a_new_model():
    m = _model()
    t, s = _unit_data()
    post = m.update(t, s)
    assert post is not m
    np.testing.assert_array_equal(m.posterior_mean, PRIOR_MEAN)  # the original is unchanged
    with pytest.raises(ValueError):
        m.posterior_mean[0] = 3.0  # read-only


# ---------------------------------------------------------------- (c) noise-free recovery


def test_noise_free_data_recovers_parameters_and_crossing():
    theta, beta, phi, noise = 2.0, 0.05, 1.0, 1e-16
    t = np.linspace(0.0, 40.0, 41)
    s = phi + theta * np.exp(beta * t)  # eps = 0; sigma^2 / 2 = 5e-17 is far below the tolerance
    weak = ExponentialDegradation(phi=phi, posterior_mean=[0.0, 0.0], posterior_cov=np.diag([1e4, 1e2]),
                                  noise_var=noise)
    post = weak.update(t, s)
    np.testing.assert_allclose(post.posterior_mean, [math.log(theta), beta], rtol=1e-6)
    d, t_now = 60.0, 30.0
    t_cross = math.log((d - phi) / theta) / beta  # phi + theta exp(beta t) = D, solved by hand
    draws = post.predict_rul_draws(t_now, d, n_draws=500, rng=np.random.default_rng(5))
    np.testing.assert_allclose(draws, t_cross - t_now, rtol=1e-6)
    # past the crossing: 0; a horizon shorter than the crossing: the horizon
    np.testing.assert_array_equal(post.predict_rul_draws(t_cross + 1.0, d, n_draws=20), 0.0)
    np.testing.assert_array_equal(post.predict_rul_draws(t_now, d, n_draws=20, horizon_h=10.0), 10.0)


def test_falling_indicator_gives_the_horizon():
    m = ExponentialDegradation(phi=0.0, posterior_mean=[0.0, -0.1], posterior_cov=np.diag([1e-6, 1e-8]),
                               noise_var=0.01)
    np.testing.assert_array_equal(m.predict_rul_draws(5.0, 10.0, n_draws=50, horizon_h=300.0), 300.0)
    assert np.isinf(m.predict_rul_draws(5.0, 10.0, n_draws=50)).all()  # no training life known: inf
    fitted = ExponentialDegradation.fit_prior(_histories(noisy=False), phi=PHI)
    falling = ExponentialDegradation(phi=PHI, posterior_mean=[0.0, -0.1], posterior_cov=np.diag([1e-6, 1e-8]),
                                     noise_var=0.01, max_life_h=fitted.max_life_h)
    np.testing.assert_array_equal(falling.predict_rul_draws(5.0, 10.0, n_draws=5), 10 * 160.0)


# ---------------------------------------------------------------- (d) median of the RUL draws


def test_median_and_quantiles_with_only_beta_uncertain():
    # ln theta fixed (variance 1e-24), beta ~ N(0.05, 0.005^2): t_D = c / beta is decreasing in
    # beta, so the q-quantile of t_D is c / (the (1 - q)-quantile of beta)
    log_theta, mu_b, sd_b, noise, phi, d, t_now = 0.3, 0.05, 0.005, 0.2, 0.0, 50.0, 20.0
    c = math.log(d - phi) - log_theta + noise / 2
    m = ExponentialDegradation(phi=phi, posterior_mean=[log_theta, mu_b], posterior_cov=np.diag([1e-24, sd_b**2]),
                               noise_var=noise)
    draws = m.predict_rul_draws(t_now, d, n_draws=200_000, rng=np.random.default_rng(2024))
    # the sample median of beta has sd sd_b sqrt(pi/2 / n) = 1.4e-5, i.e. 0.04 h here; allow 5 sd
    # (dropping the noise_var / 2 of t_D would shift it by 0.1 / 0.05 = 2 h)
    assert np.median(draws) == pytest.approx(c / mu_b - t_now, abs=0.2)
    for q in (0.1, 0.9):
        ref = c / stats.norm(mu_b, sd_b).ppf(1 - q) - t_now
        assert np.quantile(draws, q) == pytest.approx(ref, abs=0.4)


def test_rng_seed_and_generator_agree():
    m = _model().update(*_unit_data())
    a = m.predict_rul_draws(50.0, 20.0, n_draws=100, rng=7)
    b = m.predict_rul_draws(50.0, 20.0, n_draws=100, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(m.predict_rul_draws(50.0, 20.0, n_draws=100), m.predict_rul_draws(
        50.0, 20.0, n_draws=100, rng=0))


# ---------------------------------------------------------------- (e) fit_prior


UNIT_PARAMS = np.array([[-1.2, 0.020], [-0.9, 0.031], [-1.05, 0.024], [-0.7, 0.028], [-1.3, 0.035]])
UNIT_LIVES = np.array([150.0, 110.0, 160.0, 120.0, 95.0])


def _histories(noisy: bool, sd: float = 0.05, n: int = 400):
    rng = np.random.default_rng(42)
    out = []
    for (lt, b), life in zip(UNIT_PARAMS, UNIT_LIVES, strict=True):
        t = np.linspace(0.0, life, n)
        eps = rng.normal(0.0, sd, n) if noisy else np.zeros(n)
        var = sd**2 if noisy else 0.0
        out.append((t, PHI + np.exp(lt + b * t + eps - var / 2)))
    return out


def test_fit_prior_recovers_known_parameters_noise_free():
    m = ExponentialDegradation.fit_prior(_histories(noisy=False), phi=PHI, ridge=1e-3)
    np.testing.assert_allclose(m.posterior_mean, UNIT_PARAMS.mean(axis=0), rtol=1e-9, atol=1e-12)
    c = np.cov(UNIT_PARAMS.T)  # numpy's sample covariance of the known parameters
    np.testing.assert_allclose(m.posterior_cov, c + 1e-3 * np.diag(np.diag(c)), rtol=1e-7, atol=1e-14)
    assert m.noise_var == NOISE_VAR_FLOOR  # residuals are rounding only
    assert m.max_life_h == 160.0 and m.phi == PHI


def test_fit_prior_noisy_histories():
    sd = 0.05
    m = ExponentialDegradation.fit_prior(_histories(noisy=True, sd=sd), phi=PHI)
    # 5 x 400 points: the pooled variance has a relative sd of sqrt(2 / 1990) = 3 %
    assert m.noise_var == pytest.approx(sd**2, rel=0.1)
    # per-unit OLS standard errors: ~0.005 (ln theta), ~6e-5 /h (beta); the mean of 5, well inside
    assert m.posterior_mean[0] == pytest.approx(UNIT_PARAMS[:, 0].mean(), abs=0.01)
    assert m.posterior_mean[1] == pytest.approx(UNIT_PARAMS[:, 1].mean(), abs=2e-4)


def test_fit_prior_two_histories_positive_definite():
    # the sample covariance of 2 points is rank 1 (correlation +-1); the ridge adds 1e-3 of each
    # variance, which makes it definite: det = spread_0 spread_1 ((1 + r)^2 - 1)
    m = ExponentialDegradation.fit_prior(_histories(noisy=True)[:2], phi=PHI, ridge=1e-3)
    cov = m.posterior_cov
    spread = np.diag(cov) / (1 + 1e-3)
    assert np.linalg.det(cov) == pytest.approx(spread.prod() * ((1 + 1e-3) ** 2 - 1), rel=1e-6)
    assert (np.linalg.eigvalsh(cov) > 0).all()
    np.linalg.cholesky(cov)


# ---------------------------------------------------------------- (f) bad input


def test_bad_fit_prior_inputs():
    h = _histories(noisy=False)
    low = [h[0], (h[1][0], np.where(np.arange(400) == 7, PHI, h[1][1]))]
    with pytest.raises(ValueError, match=r"histories\[1\]: s\[7\]=0\.5 .* expected S > phi"):
        ExponentialDegradation.fit_prior(low, phi=PHI)
    with pytest.raises(ValueError, match="expected at least 2"):
        ExponentialDegradation.fit_prior(h[:1], phi=PHI)
    with pytest.raises(ValueError, match=r"histories\[0\] holds 3 observations; expected at least min_points=4"):
        ExponentialDegradation.fit_prior([(h[0][0][:3], h[0][1][:3]), h[1]], phi=PHI, min_points=4)
    with pytest.raises(ValueError, match="min_points=2; expected an integer >= 3"):
        ExponentialDegradation.fit_prior(h, phi=PHI, min_points=2)
    with pytest.raises(ValueError, match=r"histories\[0\]: t_h has shape \(400,\) and s \(399,\)"):
        ExponentialDegradation.fit_prior([(h[0][0], h[0][1][:-1]), h[1]], phi=PHI)
    with pytest.raises(ValueError, match="every history gives the same ln theta"):
        ExponentialDegradation.fit_prior([h[0], h[0]], phi=PHI)


def test_bad_model_inputs():
    m = _model()
    with pytest.raises(ValueError, match=r"update: s\[1\]=0\.2 at t_h=2\.0 is not above phi=0\.5; expected S > phi"):
        m.update([1.0, 2.0], [1.0, 0.2])
    with pytest.raises(ValueError, match="update: t_h is empty"):
        m.update([], [])
    with pytest.raises(ValueError, match=r"threshold=0\.4; expected a finite indicator value above phi=0\.5"):
        m.predict_rul_draws(10.0, 0.4)
    with pytest.raises(ValueError, match="n_draws=0; expected an integer >= 1"):
        m.predict_rul_draws(10.0, 5.0, n_draws=0)
    with pytest.raises(ValueError, match=r"horizon_h=-1\.0; expected hours > 0"):
        m.predict_rul_draws(10.0, 5.0, horizon_h=-1.0)
    with pytest.raises(ValueError, match="rng='x'; expected a numpy.random.Generator"):
        m.predict_rul_draws(10.0, 5.0, rng="x")
    with pytest.raises(ValueError, match="posterior_cov=.* is not positive definite"):
        ExponentialDegradation(phi=0.0, posterior_mean=[0.0, 0.0], posterior_cov=[[1.0, 2.0], [2.0, 1.0]],
                               noise_var=1.0)
    with pytest.raises(ValueError, match=r"posterior_mean has shape \(3,\)"):
        ExponentialDegradation(phi=0.0, posterior_mean=[0.0, 0.0, 0.0], posterior_cov=np.eye(2), noise_var=1.0)
    with pytest.raises(ValueError, match="noise_var=0.0; expected a finite variance > 0"):
        ExponentialDegradation(phi=0.0, posterior_mean=[0.0, 0.0], posterior_cov=np.eye(2), noise_var=0.0)
