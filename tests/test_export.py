"""Exported pipelines (TorchScript, ONNX) agree with the eager GearnetPipeline."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_predict import S, synth, windows_of, write_checkpoint

from gearnet.cli import main


@pytest.fixture(scope="module")
def pipe_and_ckpt(tmp_path_factory):
    from gearnet.deploy.pipeline import GearnetPipeline

    ckpt = write_checkpoint(tmp_path_factory.mktemp("exp") / "best.ckpt")
    return GearnetPipeline.from_checkpoint(ckpt), ckpt


def _windows(n_h: int, n_b: int) -> np.ndarray:
    W = np.concatenate([windows_of(synth(n_h * S, False, 21)), windows_of(synth(n_b * S, True, 22))])
    W[0] = 0.0  # a constant (dead-sensor) window goes through the same guarded formulas
    return W


@pytest.mark.filterwarnings("ignore:`torch.jit.load` is deprecated:DeprecationWarning")
@pytest.mark.parametrize("mode", ["classification", "regression"])
def test_torchscript_matches_eager(tmp_path, mode, monkeypatch):
    import gearnet.deploy.export as export
    from gearnet.deploy.pipeline import GearnetPipeline

    # slices of 7 windows: the batches below run through the graph's own loop, the last slice short
    monkeypatch.setattr(export, "EXPORT_CHUNK_SAMPLES", 7 * 2 * S)
    pipe = GearnetPipeline.from_checkpoint(write_checkpoint(tmp_path / "c.ckpt", mode))
    assert export.export_chunk(pipe) == 7
    path = export.export_pipeline(pipe, tmp_path / "m.pt", "torchscript")
    extra = {"gearnet.json": ""}
    loaded = torch.jit.load(str(path), _extra_files=extra)
    meta = json.loads(extra["gearnet.json"])
    assert "prim::Loop" in str(loaded.inner.graph)  # the slicing is part of the exported graph (in the check)
    assert meta["class_names"] == ["healthy", "broken"] and meta["segment_samples"] == S
    assert meta["channels"] == ["a1", "a2"]
    for n_h, n_b in ((5, 2), (1, 0), (40, 33)):  # batch sizes other than the trace's
        W = _windows(n_h, n_b) if n_h + n_b > 1 else windows_of(synth(S, False, 1))
        with torch.no_grad():
            got = loaded(torch.as_tensor(W)).numpy()
        np.testing.assert_allclose(got, pipe.predict_proba(W), rtol=0, atol=1e-6)
        assert got.shape == (W.shape[0], 2)
        np.testing.assert_allclose(got.sum(1), 1.0, atol=1e-12)


def _op_types(graph) -> set[str]:
    """Operator types of an ONNX graph and of its subgraphs (If branches, Loop bodies)."""
    out = set()
    for node in graph.node:
        out.add(node.op_type)
        for attr in node.attribute:
            if attr.g is not None and attr.g.node:
                out |= _op_types(attr.g)
    return out


def test_onnx_matches_eager(tmp_path, pipe_and_ckpt, monkeypatch):
    pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    import gearnet.deploy.export as export

    monkeypatch.setattr(export, "EXPORT_CHUNK_SAMPLES", 4 * 2 * S)  # slices of 4 windows
    pipe, _ = pipe_and_ckpt
    path = export.export_pipeline(pipe, tmp_path / "m.onnx", "onnx")
    import onnx

    model = onnx.load(str(path))
    meta = {p.key: p.value for p in model.metadata_props}
    assert json.loads(meta["gearnet"])["class_names"] == ["healthy", "broken"]
    assert {"Loop", "Scan"} <= _op_types(model.graph)  # the slicing is part of the graph (inside Ifs)
    scan = next(n for n in model.graph.node if n.op_type == "If").attribute
    body = next(n for a in scan for n in a.g.node if n.op_type == "Scan").attribute[0].g
    assert [d.dim_value for d in body.input[0].type.tensor_type.shape.dim] == [4, 2, S]  # static slices
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    # 15 and 3 windows (the Loop, a short last slice; one slice), 1; 12 and 8: a Scan over the
    # slices of a batch that 4 divides
    for W in (_windows(9, 6), _windows(2, 1), windows_of(synth(S, True, 3)), _windows(7, 5), _windows(4, 4)):
        got = sess.run(["probabilities"], {"windows": W.astype(np.float64)})[0]
        np.testing.assert_allclose(got, pipe.predict_proba(W), rtol=0, atol=1e-6)
        assert got.shape == (len(W), 2)


def test_export_cli(tmp_path, pipe_and_ckpt, capsys):
    _, ckpt = pipe_and_ckpt
    out = tmp_path / "model.pt"
    args = ["export", "--checkpoint", str(ckpt), "--format", "torchscript", "--out", str(out)]
    assert main(args) == 0 and out.exists()
    assert "input 'windows' float (float64 inside) [batch, 2, 256]" in capsys.readouterr().out
    assert main(args) == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["export", "--checkpoint", str(tmp_path / "none.ckpt"), "--out", str(tmp_path / "x.pt")]) == 2
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.filterwarnings("ignore:`torch.jit.load` is deprecated:DeprecationWarning")
def test_a_nan_window_is_no_class_and_a_wrong_length_is_refused_in_both_exports(tmp_path, pipe_and_ckpt):
    ort = pytest.importorskip("onnxruntime")
    import gearnet.deploy.export as export

    pipe, _ = pipe_and_ckpt
    W = _windows(2, 2)
    W[1, 0, 17] = np.nan  # one NaN sample
    W[2, 1, 3] = np.inf
    ts = torch.jit.load(str(export.export_pipeline(pipe, tmp_path / "m.pt", "torchscript")))
    sess = ort.InferenceSession(str(export.export_pipeline(pipe, tmp_path / "m.onnx", "onnx")),
                                providers=["CPUExecutionProvider"])
    with torch.no_grad():
        got_ts = ts(torch.as_tensor(W)).numpy()
    got_onnx = sess.run(["probabilities"], {"windows": W})[0]
    for got in (got_ts, got_onnx):
        # the contract: every probability of a non-finite window is NaN, so no class can be read from it
        assert np.isnan(got[1:3]).all()
        assert np.isfinite(got[[0, 3]]).all()
        np.testing.assert_allclose(got[[0, 3]], pipe.predict_proba(W[[0, 3]]), atol=1e-6)
    longer = np.zeros((1, 2, S + 7))
    with pytest.raises(torch.jit.Error, match=rf"windows must be \[batch, 2, {S}\].*got \[1, 2, {S + 7}\]"):
        ts(torch.as_tensor(longer))
    with pytest.raises(Exception, match=rf"index: 2 Got: {S + 7} Expected: {S}"):
        sess.run(["probabilities"], {"windows": longer})
