"""Rules a person can read (issue 35): the consequents' conditioning, each term's share of its
rule's output variance, the quantiles a membership set covers and collapsed sets flagged."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch

from gearnet.features.standardize import FeatureScaler, feature_units, training_feature_stats
from gearnet.models.anfis.diagnostics import consequent_conditioning, rule_input_moments, variance_shares
from gearnet.models.anfis.layer import ANFISLayer
from gearnet.models.anfis.rules_text import COEFFICIENT_BOUND_Z, format_rules


def _layer(X, n_out=2, seed=0):
    layer = ANFISLayer(X.shape[1], n_out, n_mfs=2).double().init_from_data(X)
    with torch.no_grad():
        layer.consequents.copy_(torch.as_tensor(np.random.default_rng(seed).normal(size=layer.consequents.shape)))
    return layer


def _phi_reference(layer, X):
    """Phi by hand: normalised firing strengths (product of Gaussians) times [x, 1]."""
    c = layer.centres.detach().numpy()
    s = np.exp(layer.log_sigma.detach().numpy())
    rule_mf = layer.rule_mf.numpy()
    w = np.ones((X.shape[0], rule_mf.shape[0]))
    for r, mfs in enumerate(rule_mf):
        for i, j in enumerate(mfs):
            w[:, r] *= np.exp(-0.5 * ((X[:, i] - c[i, j]) / s[i, j]) ** 2)
    wbar = w / w.sum(axis=1, keepdims=True)
    xt = np.c_[X, np.ones(len(X))]
    return (wbar[:, :, None] * xt[:, None, :]).reshape(len(X), -1), wbar


def test_condition_numbers_match_numpy_on_the_unit_column_design():
    X = np.random.default_rng(1).normal(size=(300, 2))
    layer = _layer(X)
    phi, _ = _phi_reference(layer, X)
    phi_s = phi / np.linalg.norm(phi, axis=0)
    ridge = 1e-2
    out = consequent_conditioning(layer, X, ridge)
    assert out["condition_number"] == pytest.approx(np.linalg.cond(phi_s), rel=1e-8)
    assert out["condition_number_solved"] == pytest.approx(np.linalg.cond(phi_s.T @ phi_s + ridge * np.eye(12)),
                                                           rel=1e-8)
    assert out["rank"] == np.linalg.matrix_rank(phi_s) == 12 and out["n_params"] == 12
    assert out["max_abs_coefficient"] == pytest.approx(np.abs(layer.consequents.detach().numpy()[..., :2]).max())


def test_a_duplicated_input_makes_the_design_rank_deficient():
    x = np.random.default_rng(2).normal(size=(200, 1))
    X = np.c_[x, x]  # two identical inputs: the columns of each rule's z's coincide
    out = consequent_conditioning(_layer(X), X, 0.0)
    phi, _ = _phi_reference(_layer(X), X)
    assert out["rank"] == np.linalg.matrix_rank(phi / np.linalg.norm(phi, axis=0)) < out["n_params"]
    assert out["condition_number"] > 1e12


def test_rule_moments_and_variance_shares_match_numpy_weighted_statistics():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(500, 3)) @ np.array([[1.0, 0.8, 0.0], [0.0, 0.6, 0.3], [0.0, 0.0, 1.0]])
    layer = _layer(X)
    _, wbar = _phi_reference(layer, X)
    mom = rule_input_moments(layer, X)
    r = 5
    np.testing.assert_allclose(mom["cov"][r], np.cov(X.T, aweights=wbar[:, r], bias=True), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(mom["weight"], wbar.sum(0) / wbar.sum(), rtol=1e-12)
    a = np.array([2.0, -3.0, 0.5])
    f = X @ a
    ref = [np.cov(a[i] * X[:, i], f, aweights=wbar[:, r], bias=True)[0, 1]
           / np.cov(f, aweights=wbar[:, r], bias=True) for i in range(3)]
    shares = variance_shares(a, np.asarray(mom["cov"][r]))
    np.testing.assert_allclose(shares, ref, rtol=1e-9)
    assert shares.sum() == pytest.approx(1.0)


def _quantile_payload(centres=None, sigma=None):
    rng = np.random.default_rng(4)
    F = np.column_stack([np.exp(rng.uniform(3.3, 6.0, 400)), rng.normal(0.0, 1.0, 400)])  # "std"-like, "skewness"
    sc = FeatureScaler("quantile").fit(F, ["std", "skewness"])
    Z = sc.transform(F)
    layer = ANFISLayer(2, 1, n_mfs=2).double().init_from_data(Z)
    with torch.no_grad():
        if centres is not None:
            layer.centres.copy_(torch.as_tensor(centres))
            layer.log_sigma.copy_(torch.log(torch.as_tensor(sigma)))
        layer.consequents.zero_()
        layer.consequents[0, :, 0] = 3.0
        layer.consequents[0, :, 1] = 4.0
    payload = {"anfis": layer.to_dict(), "feature_names": ["std", "skewness"], "scaling": sc.state_dict(),
               "feature_stats": training_feature_stats(Z), "class_names": ["a"], "output_mode": "regression"}
    return F, Z, layer, payload


def test_shares_quantiles_and_the_bound_are_printed():
    F, Z, layer, payload = _quantile_payload()
    # every rule sees inputs of identity covariance: a = (3, 4) gives 9/25 = 36 % and 16/25 = 64 %
    payload["rule_inputs"] = {"cov": np.tile(np.eye(2), (4, 1, 1)).tolist()}
    to_units, train_range = feature_units(payload)
    text = format_rules(payload, to_units=to_units, train_range=train_range)
    assert text.count("+ 3*z(std) [36%] + 4*z(skewness) [64%]") == 4
    assert f"largest |consequent coefficient| in z units: 4 (within the bound {COEFFICIENT_BOUND_Z:g}" in text
    # the quantiles the low set of skewness covers: the empirical CDF (numpy) at centre -+ sigma
    c = layer.centres.detach().numpy()
    s = np.exp(layer.log_sigma.detach().numpy())
    lo_j = int(np.argmin(c[1, :2]))
    q_hi = np.mean(Z[:, 1] <= c[1, lo_j] + s[1, lo_j])
    got = re.search(r"skewness: low \(centre [^,]+, -\+1 sigma [^,]+, covers q ([\d.]+)\.\.([\d.]+)", text)
    assert float(got.group(1)) == pytest.approx(0.0, abs=0.005)
    assert float(got.group(2)) == pytest.approx(q_hi, abs=0.011)  # percentiles at 1 % steps
    assert "every membership set has a nonzero range in feature units" in text and "COLLAPSED" not in text


def test_a_set_beyond_the_training_edge_is_flagged_collapsed_in_the_rules_and_the_figure():
    from gearnet.models.plots import plot_membership_functions

    # the "high" set of std centred 3 z above the training maximum (about 1.73) with sigma 0.5:
    # both ends of -+1 sigma clip to the largest training value (the 399..399)
    F, Z, layer, payload = _quantile_payload(centres=[[-1.7, 4.7], [-1.7, 1.7]], sigma=[[1.4, 0.5], [1.4, 1.4]])
    to_units, train_range = feature_units(payload)
    text = format_rules(payload, to_units=to_units, train_range=train_range)
    top = f"{F[:, 0].max():.4g}"
    assert f"high (centre {top}, -+1 sigma {top}..{top}, covers q 1.00..1.00; COLLAPSED" in text
    assert text.count("COLLAPSED") == 1 and "collapsed membership sets: 1" in text
    fig = plot_membership_functions(layer, ["std", "skewness"], to_units=to_units, train_range=train_range,
                                    percentiles=payload["feature_stats"]["percentiles"])
    legends = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes]
    assert "high (COLLAPSED)" in legends[0] and not any("COLLAPSED" in t for t in legends[1])
    assert fig.axes[0].get_title() == "COLLAPSED: high"


def test_an_anfis_run_reports_its_conditioning_and_its_checkpoint_prints_the_shares(tmp_path, capsys):
    """End to end on a small store: metrics.json holds the condition numbers of the kept fit
    (its largest |a| checked against best.ckpt), gearnet rules prints the shares."""
    import json

    from gearnet.cli import main
    from gearnet.deploy.checkpoints import safe_load_checkpoint
    from gearnet.store import SignalStoreWriter
    from gearnet.training.experiment import run
    from tests.test_train import _cfg

    path = tmp_path / "s.h5"
    rng = np.random.default_rng(5)
    t = np.arange(512) / 25600.0
    with SignalStoreWriter(path, fs_hz=25600.0, class_names=["healthy", "broken"], channel_names=["y1"],
                           segment_samples=512) as w:
        for c in range(2):
            for run_i in range(6):
                x = (1.0 + 0.5 * c) * np.sin(2 * np.pi * 400 * t)[None, None, :]
                x = x + 0.1 * rng.standard_normal((5, 1, 512))
                if c == 1:
                    x[:, :, ::97] += 2.0
                w.append(x, label=c, fault=["healthy", "broken"][c], run_id=c * 6 + run_i, speed_rpm=1200.0,
                         load_nm=11.0)
    out = tmp_path / "run"
    metrics = run(_cfg(out, ["task=detection", "data=store", f"data.path={path}", "~logger", "model.ridge=0.01"]),
                  out)
    cons = metrics["consequents"]
    assert cons["ridge"] == 0.01 and cons["rank"] <= cons["n_params"] == 8 * 4
    assert json.loads((out / "metrics.json").read_text())["repeats"][0]["consequents"] == cons
    payload = safe_load_checkpoint(out / "checkpoints" / "best.ckpt")["gearnet"]
    layer = ANFISLayer.from_dict(payload["anfis"]).double()
    split = json.loads((out / "split.json").read_text())
    assert "rule_inputs" in payload and np.asarray(payload["rule_inputs"]["cov"]).shape == (8, 3, 3)
    assert cons["max_abs_coefficient"] == pytest.approx(np.abs(np.asarray(payload["anfis"]["state"]["consequents"])
                                                               [..., :3]).max())
    assert len(split["validation"]) > 0
    assert main(["rules", str(out / "checkpoints" / "best.ckpt")]) == 0
    printed = capsys.readouterr().out
    assert "share of the rule's output variance on the training data" in printed
    assert re.search(r"\*z\([a-z_]+\) \[-?\d+%\]", printed)
    assert "largest |consequent coefficient| in z units:" in printed
    assert layer.n_rules == 8
