"""Inference throughput: raw windows -> class probabilities, features included, on one core.

Pipeline of a SpectraQuest-sized checkpoint: 4 channels x 2048-sample windows, 13 indicators per
channel, 6 Fisher-selected features, standardisation, ANFIS (grid, 2 MFs per input = 64 rules).
Measured with one thread (``torch.set_num_threads(1)``, ONNX Runtime ``intra_op_num_threads=1``),
so the figures are windows per second per core.  Target: >= 1000 windows/s/core for the exported
pipeline.  Baselines from the same run: a per-window NumPy loop computing the same six features
and the same ANFIS (checked to agree), and the eager pipeline called one window at a time.
"""

from __future__ import annotations

import os
import pathlib
import tempfile
import time

import numpy as np
import torch

C, S, BATCH = 4, 2048, 256
MASK = [[0, 4], [0, 5], [1, 3], [2, 1], [3, 10], [1, 2]]  # kurt a1, CF a1, RMS a2, std a3, IF a4, skew a2


def _signals(n: int, broken: bool, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(S)
    x = rng.normal(size=(n, C, S)) + np.sin(2 * np.pi * t / 37.0)
    if broken:
        x[:, 0, ::61] += 6.0
        x[:, 1] *= 1.5
    return x


def _payload() -> dict:
    from gearnet.features.indicators import compute_indicators
    from gearnet.models.anfis import ANFISLayer

    W = np.concatenate([_signals(200, False, 1), _signals(200, True, 2)])
    y = np.repeat([0, 1], 200)
    F = compute_indicators(W)
    Fm = np.stack([F[:, c, i] for c, i in MASK], 1)
    mean, scale = Fm.mean(0), Fm.std(0)
    X = torch.as_tensor((Fm - mean) / scale)
    layer = ANFISLayer(len(MASK), 2, n_mfs=2).init_from_data(X)
    T = torch.nn.functional.one_hot(torch.as_tensor(y), 2).double()
    theta = torch.linalg.lstsq(layer.design_matrix(X), T, driver="gelsd").solution
    with torch.no_grad():
        layer.consequents.copy_(theta.T.reshape(2, layer.n_rules, len(MASK) + 1))
    return {
        "anfis": layer.to_dict(), "channels": ["a1", "a2", "a3", "a4"], "channel_indices": [0, 1, 2, 3],
        "indicator_settings": {}, "mask": MASK, "feature_mean": mean.tolist(),
        "feature_scale": scale.tolist(), "class_names": ["healthy", "broken"], "fs_hz": 1.0,
        "segment_samples": S, "output_mode": "classification", "class_codes": None, "task": "detection",
    }


def _numpy_window(x: np.ndarray, p: dict) -> np.ndarray:
    """Baseline: one window [C, S] -> probabilities, plain NumPy, the six features directly."""
    a1, a2, a3, a4 = x
    d1 = a1 - a1.mean()
    rms1 = np.sqrt(np.mean(a1 * a1))
    d2 = a2 - a2.mean()
    f = np.array([
        np.mean(d1**4) / np.mean(d1**2) ** 2,
        np.abs(a1).max() / rms1,
        np.sqrt(np.mean(a2 * a2)),
        np.std(a3, ddof=1),
        np.abs(a4).max() / np.mean(np.abs(a4)),
        np.mean(d2**3) / np.mean(d2**2) ** 1.5,
    ])
    z = (f - p["mean"]) / p["scale"]
    logmu = -0.5 * ((z[:, None] - p["c"]) / p["sig"]) ** 2  # [n, M]
    logw = logmu[np.arange(z.size)[:, None], p["rule_mf"]].sum(0)  # rule_mf [n, R] -> [R]
    w = np.exp(logw - logw.max())
    wbar = w / w.sum()
    out = (p["cons"] @ np.append(z, 1.0) * wbar).sum(1)  # [O, R] -> [O]
    e = np.exp(out - out.max())
    return e / e.sum()


def _rate(fn, n_windows: int, min_time: float = 1.0) -> float:
    fn()  # warm-up
    reps, t0 = 0, time.perf_counter()
    while True:
        fn()
        reps += 1
        dt = time.perf_counter() - t0
        if dt >= min_time:
            return reps * n_windows / dt


def main() -> None:
    from gearnet.deploy.export import export_pipeline
    from gearnet.deploy.pipeline import GearnetPipeline

    torch.set_num_threads(1)
    payload = _payload()
    pipe = GearnetPipeline(payload).eval()
    W = np.concatenate([_signals(BATCH // 2, False, 3), _signals(BATCH // 2, True, 4)])
    Wt = torch.as_tensor(W)
    ref = pipe.predict_proba(W)
    L = pipe.layer
    nparams = {
        "mean": np.asarray(payload["feature_mean"]), "scale": np.asarray(payload["feature_scale"]),
        "c": L.centres.detach().numpy(), "sig": np.exp(L.log_sigma.detach().numpy()),
        "rule_mf": L.rule_mf.numpy().T, "cons": L.consequents.detach().numpy(),
    }
    n_base = 64
    base = np.stack([_numpy_window(w, nparams) for w in W[:n_base]])
    print(f"pipeline: {C} channels x {S} samples, {len(MASK)} features, {L.n_rules} rules; batch {BATCH}; 1 thread")
    print(f"numpy baseline vs pipeline: max |dp| = {np.abs(base - ref[:n_base]).max():.1e}")

    rates = {}
    rates["numpy per-window loop (baseline)"] = _rate(lambda: [_numpy_window(w, nparams) for w in W[:n_base]], n_base)
    with torch.no_grad():
        rates["eager pipeline, one window per call"] = _rate(lambda: [pipe(Wt[i : i + 1]) for i in range(n_base)], n_base)
        rates[f"eager pipeline, batch {BATCH}"] = _rate(lambda: pipe(Wt), BATCH)
    with tempfile.TemporaryDirectory() as tmp:
        ts = torch.jit.load(str(export_pipeline(pipe, pathlib.Path(tmp) / "m.pt", "torchscript")))
        with torch.no_grad():
            diff_ts = (ts(Wt) - torch.as_tensor(ref)).abs().max().item()
            for bs in (1, 32, BATCH):
                chunks = [Wt[i : i + bs] for i in range(0, BATCH, bs)][: max(1, 64 // bs)]
                n = sum(c.shape[0] for c in chunks)
                rates[f"exported TorchScript, batch {bs}"] = _rate(lambda ch=chunks: [ts(c) for c in ch], n)
        try:
            import onnxruntime as ort

            so = ort.SessionOptions()
            so.intra_op_num_threads = 1
            so.inter_op_num_threads = 1
            path = export_pipeline(pipe, pathlib.Path(tmp) / "m.onnx", "onnx")
            sess = ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])
            diff_onnx = np.abs(sess.run(None, {"windows": W})[0] - ref).max()
            for bs in (1, 32, BATCH):
                chunks = [W[i : i + bs] for i in range(0, BATCH, bs)][: max(1, 64 // bs)]
                n = sum(c.shape[0] for c in chunks)
                rates[f"exported ONNX (onnxruntime), batch {bs}"] = _rate(
                    lambda ch=chunks: [sess.run(None, {"windows": c}) for c in ch], n)
        except ImportError:
            diff_onnx = None
    print(f"exported vs eager: TorchScript max |dp| = {diff_ts:.1e}"
          + (f", ONNX max |dp| = {diff_onnx:.1e}" if diff_onnx is not None else " (onnxruntime not installed)"))
    b = rates["numpy per-window loop (baseline)"]
    for name, r in rates.items():
        print(f"  {name:42s} {r:10.0f} windows/s/core   x{r / b:6.1f} vs baseline")
    best = max(v for k, v in rates.items() if k.startswith("exported"))
    print(f"exported pipeline: {best:.0f} windows/s/core (target >= 1000: {'met' if best >= 1000 else 'NOT met'})")


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    main()
