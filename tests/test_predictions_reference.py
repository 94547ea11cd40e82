"""The inference pipeline against an independent NumPy chain, for every indicator, scaling and
model kind: per-window numpy/scipy.stats indicators (tests/test_indicators.reference), the numpy
FeatureScaler.transform, a numpy ANFIS (tests/test_predict.ref_anfis) or the scikit-learn model's
own predict_proba.  Probabilities agree to 1e-6 -- the pipeline computes only the model's inputs,
in one pass over its channels, and the exported graphs run the batch in slices; none of it may
change a prediction."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from test_indicators import reference
from test_predict import ref_anfis, synth

from gearnet.features import INDICATORS, IndicatorSettings
from gearnet.features.standardize import FeatureScaler, training_feature_stats

S = 512
CHANNELS = ["a1", "a2", "a3", "a4"]
# masks over the 4 channels: every indicator at least once, some channels unused, repeats
MASKS = {
    "all13": [[c % 4, i] for c, i in zip(range(13), range(13), strict=True)],
    "bench": [[0, 4], [0, 5], [1, 3], [1, 2], [2, 1], [3, 10]],
    "gapped": [[3, 6], [0, 8], [3, 11]],  # channels 0 and 3 only: gathered, not a slice
    "one": [[2, 9]],
}


def _windows(n: int, broken: bool, seed: int) -> np.ndarray:
    x = synth(n * S, broken, seed)
    return np.stack([x[k * S : (k + 1) * S].T for k in range(n)]).astype(np.float32).astype(np.float64)


@pytest.fixture(scope="module")
def data():
    train = np.concatenate([_windows(30, False, 1), _windows(30, True, 2)])
    test = np.concatenate([_windows(7, False, 3), _windows(6, True, 4)])
    test[0, 1] = 0.0  # a dead channel (its ratios follow the documented constant-window policy,
    return train, np.repeat([0, 1], 30), test  # where the reference has 0/0: compared from window 1 on)


def _ref_features(W: np.ndarray, mask, st: IndicatorSettings) -> np.ndarray:
    return np.array([[reference(w[c], st)[i] for c, i in mask] for w in W])


def _payload(train, y, mask, scaling: str, st: IndicatorSettings, model: str):
    from gearnet.models.anfis.layer import ANFISLayer

    F = _ref_features(train, mask, st)
    names = [f"{CHANNELS[c]}:{INDICATORS[i]}" for c, i in mask]
    scaler = FeatureScaler(scaling).fit(F, names)
    X = scaler.transform(F)
    payload = {
        "feature_names": names, "channels": CHANNELS, "channel_indices": [0, 1, 2, 3],
        "indicator_settings": st.to_dict(), "mask": mask, "feature_mean": scaler.center_.tolist(),
        "feature_scale": scaler.scale_.tolist(), "scaling": scaler.state_dict(),
        "feature_stats": training_feature_stats(X), "class_names": ["healthy", "broken"], "fs_hz": 1.0,
        "segment_samples": S, "output_mode": "classification", "class_codes": None, "task": "detection",
    }
    if model == "anfis":
        layer = ANFISLayer(len(mask), 2, n_mfs=2 if len(mask) <= 6 else 1).init_from_data(X)
        T = torch.nn.functional.one_hot(torch.as_tensor(y), 2).double()
        theta = torch.linalg.lstsq(layer.design_matrix(torch.as_tensor(X)), T, driver="gelsd").solution
        with torch.no_grad():
            layer.consequents.copy_(theta.T.reshape(2, layer.n_rules, len(mask) + 1))
        payload["anfis"] = layer.to_dict()
        return payload, scaler, layer
    from sklearn.neighbors import KNeighborsClassifier

    from gearnet.models.persist import dump_sklearn

    est = KNeighborsClassifier(n_neighbors=5).fit(X, y)
    payload["sklearn"] = dump_sklearn(est)
    return payload, scaler, est


def _softmax(o: np.ndarray) -> np.ndarray:
    e = np.exp(o - o.max(1, keepdims=True))
    return e / e.sum(1, keepdims=True)


CASES = [("all13", "quantile", IndicatorSettings(), "anfis"),
         ("all13", "standard", IndicatorSettings(entropy="wentropy", eop="mean", peak="max"), "anfis"),
         ("all13", "robust", IndicatorSettings(entropy="histogram", bias_corrected=True, std_ddof=0), "knn"),
         ("bench", "quantile", IndicatorSettings(), "anfis"),
         ("bench", "log", IndicatorSettings(kurtosis_excess=True), "knn"),
         ("gapped", "quantile", IndicatorSettings(), "anfis"),
         ("one", "standard", IndicatorSettings(), "anfis")]


@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(str(v) for v in c[:2]) + f"-{c[3]}")
def test_pipeline_probabilities_equal_the_numpy_chain(data, case):
    from gearnet.deploy.pipeline import GearnetPipeline

    mask_name, scaling, st, model = case
    train, y, test = data
    payload, scaler, fitted = _payload(train, y, MASKS[mask_name], scaling, st, model)
    Z = scaler.transform(_ref_features(test[1:], MASKS[mask_name], st))
    if model == "anfis":
        expected = _softmax(ref_anfis(fitted, Z))
    else:
        expected = fitted.predict_proba(Z)
    pipe = GearnetPipeline(payload).eval()
    out = pipe.predict_windows(test, batch_size=5)  # batches of 5: a short last batch too
    np.testing.assert_allclose(out.proba[1:], expected, rtol=0, atol=1e-6)
    np.testing.assert_allclose(out.inputs[1:], Z, rtol=0, atol=1e-6)
    assert np.isfinite(out.proba[0]).all()
    assert out.flat[0].tolist() == [False, True, False, False] and not out.flat[1:].any()


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
@pytest.mark.parametrize("case", [CASES[0], CASES[1], CASES[5]], ids=["all13-quantile", "all13-variants", "gapped"])
def test_exported_graphs_of_every_indicator_match_eager(tmp_path, data, case, monkeypatch):
    """TorchScript and ONNX of pipelines reading all 13 indicators (and two variant sets, and a
    channel gather), through the graphs' own slicing loop."""
    import gearnet.deploy.export as export
    from gearnet.deploy.pipeline import GearnetPipeline

    monkeypatch.setattr(export, "EXPORT_CHUNK_SAMPLES", 4 * 4 * S)  # slices of 4 windows
    mask_name, scaling, st, model = case
    train, y, test = data
    pipe = GearnetPipeline(_payload(train, y, MASKS[mask_name], scaling, st, model)[0]).eval()
    want = pipe.predict_proba(test)
    ts = torch.jit.load(str(export.export_pipeline(pipe, tmp_path / "m.pt", "torchscript")))
    with torch.no_grad():
        np.testing.assert_allclose(ts(torch.as_tensor(test)).numpy(), want, rtol=0, atol=1e-9)
    ort = pytest.importorskip("onnxruntime")
    sess = ort.InferenceSession(str(export.export_pipeline(pipe, tmp_path / "m.onnx", "onnx")),
                                providers=["CPUExecutionProvider"])
    np.testing.assert_allclose(sess.run(None, {"windows": test})[0], want, rtol=0, atol=1e-9)
    # 12 windows: a Scan over three slices of 4 (a batch the slice divides)
    np.testing.assert_allclose(sess.run(None, {"windows": test[1:]})[0], want[1:], rtol=0, atol=1e-9)
