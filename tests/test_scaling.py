"""features.scaling: standard, robust, quantile and log, against scikit-learn; torch path = numpy path."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from sklearn.preprocessing import QuantileTransformer, RobustScaler, StandardScaler

from gearnet.features.standardize import FeatureScaler, ScalingModule

NAMES = ["rms", "kurtosis", "a1:s_alpha"]


@pytest.fixture(scope="module")
def features():
    rng = np.random.default_rng(0)
    train = np.exp(rng.normal(size=(400, 3)) * [2.0, 0.3, 1.0])  # positive, heavy right tail
    test = np.exp(rng.normal(size=(60, 3)) * [3.0, 0.5, 1.5])  # wider: values beyond the training range
    return train, test


def test_standard_and_robust_match_scikit_learn(features):
    train, test = features
    np.testing.assert_allclose(FeatureScaler("standard").fit(train, NAMES).transform(test),
                               StandardScaler().fit(train).transform(test), rtol=1e-12)
    np.testing.assert_allclose(FeatureScaler("robust").fit(train, NAMES).transform(test),
                               RobustScaler().fit(train).transform(test), rtol=1e-12)


def test_quantile_is_the_empirical_cdf_then_z(features):
    train, test = features
    qt = QuantileTransformer(n_quantiles=400, output_distribution="uniform").fit(train)
    u_train, u_test = qt.transform(train), qt.transform(test)
    expected = (u_test - u_train.mean(0)) / u_train.std(0)
    np.testing.assert_allclose(FeatureScaler("quantile").fit(train, NAMES).transform(test), expected, atol=1e-12)


def test_log_applies_to_positive_amplitude_indicators_only(features):
    train, test = features
    s = FeatureScaler("log").fit(train, NAMES)
    assert s.log_features == [True, False, True]  # kurtosis is dimensionless: left linear
    g = np.column_stack([np.log(train[:, 0]), train[:, 1], np.log(train[:, 2])])
    gt = np.column_stack([np.log(test[:, 0]), test[:, 1], np.log(test[:, 2])])
    np.testing.assert_allclose(s.transform(test), (gt - g.mean(0)) / g.std(0), rtol=1e-12)
    # an amplitude feature with a non-positive training value is not logged
    shifted = train.copy()
    shifted[0, 0] = 0.0
    assert FeatureScaler("log").fit(shifted, NAMES).log_features == [False, False, True]


@pytest.mark.parametrize("kind", ["standard", "robust", "quantile", "log"])
def test_torch_path_equals_numpy_path_and_round_trips(features, kind):
    train, test = features
    s = FeatureScaler(kind).fit(train, NAMES)
    state = s.state_dict()
    torch_out = ScalingModule(state)(torch.as_tensor(test)).numpy()
    np.testing.assert_allclose(torch_out, s.transform(test), atol=1e-12)
    np.testing.assert_allclose(FeatureScaler.from_state_dict(state).transform(test), s.transform(test), rtol=0)


def test_bad_scaling_is_named():
    with pytest.raises(ValueError, match=r"features.scaling 'minmax' is not supported; "
                                         r"valid: \['standard', 'robust', 'quantile', 'log'\]"):
        FeatureScaler("minmax")


@pytest.mark.parametrize("kind", ["quantile", "log"])
def test_exported_onnx_pipeline_keeps_the_scaling(tmp_path, kind):
    pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    from test_predict import S, make_payload, ref_features, synth, windows_of

    from gearnet.deploy.export import export_pipeline
    from gearnet.deploy.pipeline import GearnetPipeline

    payload = make_payload()
    W = np.concatenate([windows_of(synth(30 * S, b, seed=30 + b)) for b in (0, 1)])
    payload["scaling"] = FeatureScaler(kind).fit(ref_features(W), ["kurtosis", "crest_factor", "rms"]).state_dict()
    pipe = GearnetPipeline(payload)
    path = export_pipeline(pipe, tmp_path / "m.onnx", "onnx")
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = sess.run(["probabilities"], {"windows": W[:17]})[0]
    np.testing.assert_allclose(got, pipe.predict_proba(W[:17]), atol=1e-9)


@pytest.mark.parametrize("n_train", [2, 3, 17, 400, 1500])
def test_quantile_search_finds_every_interval(n_train):
    """The two-step interval search of ScalingModule (every G-th quantile, then one block) gives
    np.interp's map for any quantile count (K = min(1000, n): a partial last block, G = 1 or 2),
    for values exactly on a quantile, below, above and between them, and for repeated training
    values (tied quantiles, where np.interp's plateau and the count agree)."""
    rng = np.random.default_rng(n_train)
    train = rng.gamma(2.0, size=(n_train, 2))
    train[: n_train // 3, 1] = 1.5  # a third of the training values tied
    s = FeatureScaler("quantile").fit(train)
    q = s.quantiles_
    test = np.concatenate([q, q[:-1] + 0.5 * np.diff(q, axis=0), [q.min(0) - 1.0, q.max(0) + 2.0],
                           rng.gamma(2.0, size=(50, 2))])
    got = ScalingModule(s.state_dict())(torch.as_tensor(test)).numpy()
    np.testing.assert_allclose(got, s.transform(test), rtol=0, atol=1e-12)
