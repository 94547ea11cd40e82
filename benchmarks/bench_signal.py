"""Signal models against the 13-indicator ANFIS pipeline: training and inference speed, one core.

    make bench BENCH=signal          # or: .venv/bin/python benchmarks/bench_signal.py

Windows of the default simulated dataset's shape (1 channel x 2560 samples, 6 classes; synthetic
signals here, so nothing is generated), everything on one thread (``torch.set_num_threads(1)``,
ONNX Runtime ``intra_op_num_threads=1``), CPU.  Three models, each as ``train.py`` trains it:

* ``anfis`` -- the 13-indicator pipeline: the 13 indicators of every window, Fisher top 3,
  quantile scaling, ANFIS (2 MFs, 8 rules) by hybrid learning under Lightning (200 epochs);
* ``cnn_anfis`` -- WDCNN trunk -> 4 learned features -> batch norm -> ANFIS (16 rules), Adam,
  mini-batches of 64 (40 epochs);
* ``cnn`` -- WDCNN with its softmax head (40 epochs).

Training: ``windows/s`` = training windows x epochs / fit time (what one epoch costs), and the
time of a whole default fit of the same windows (the indicator pipeline's feature pass included).
Inference: raw windows -> probabilities, windows/s/core, eager (batch 256) and exported
(TorchScript and ONNX Runtime, batch 256).  Ratios are against the indicator pipeline, measured
in the same run.
"""

from __future__ import annotations

import os
import pathlib
import sys
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

N_TRAIN, N, CLASSES, BATCH = 384, 2560, 6, 256
EPOCHS = {"anfis": 200, "cnn_anfis": 40, "cnn": 40}
TIMED_EPOCHS = 3  # CNN epochs timed (after one warm-up epoch); the default fit is extrapolated


def _windows(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(N) / 25600.0
    y = np.arange(n) % CLASSES
    x = np.sin(2 * np.pi * 380 * t)[None, None, :] * (1 + 0.05 * y[:, None, None]) + rng.normal(size=(n, 1, N)) * 0.3
    for c in range(1, CLASSES):
        x[y == c, 0, 100 * c :: 1280] += 2.0
    return x, y


def _rate(fn, n_windows: int, min_time: float = 1.0) -> float:
    fn()
    reps, t0 = 0, time.perf_counter()
    while True:
        fn()
        reps += 1
        dt = time.perf_counter() - t0
        if dt >= min_time:
            return reps * n_windows / dt


def _quiet_trainer(epochs: int):
    import pytorch_lightning as pl

    return pl.Trainer(max_epochs=epochs, accelerator="cpu", deterministic=True, logger=False,
                      enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False)


def _indicator_pipeline(x: np.ndarray, y: np.ndarray):
    """Fit the 13-indicator ANFIS pipeline; ``(seconds, payload, epoch windows/s)``."""
    from gearnet.features import rank_features, select_features
    from gearnet.features.indicators import INDICATORS, compute_indicators
    from gearnet.features.standardize import FeatureScaler
    from gearnet.models import ANFISModule

    t0 = time.perf_counter()
    F = np.asarray(compute_indicators(x))
    t_feat = time.perf_counter() - t0
    ranking = rank_features(F, y, names=INDICATORS, channels=["y1"])
    sel = select_features(ranking, k=3)
    scaler = FeatureScaler("quantile").fit(sel.apply(F), sel.labels)
    X = scaler.transform(sel.apply(F))
    module = ANFISModule(3, CLASSES, learning="hybrid", step_rule="matlab", ridge=1e-8).init_from_data(X)
    Xt, yt = torch.as_tensor(X), torch.as_tensor(y)
    loader = torch.utils.data.DataLoader([(Xt, yt)], batch_size=None)
    t1 = time.perf_counter()
    _quiet_trainer(EPOCHS["anfis"]).fit(module, loader)
    t_fit = time.perf_counter() - t1
    mask = [[0, int(i)] for i in sel.indices]
    payload = {"anfis": module.layer.to_dict(), "channels": ["y1"], "channel_indices": [0], "indicator_settings": {},
               "mask": mask, "feature_mean": scaler.center_.tolist(), "feature_scale": scaler.scale_.tolist(),
               "scaling": scaler.state_dict(), "class_names": [f"c{i}" for i in range(CLASSES)], "fs_hz": 25600.0,
               "segment_samples": N, "output_mode": "classification", "class_codes": None}
    return t_feat + t_fit, payload, len(y) * EPOCHS["anfis"] / t_fit


def _signal(arch: str, x: np.ndarray, y: np.ndarray):
    """Train ``arch``; ``(epoch windows/s, module, input mean, scale)``."""
    import pytorch_lightning as pl

    from gearnet.models.deep.lightning_module import SignalModule

    pl.seed_everything(0, verbose=False)
    mean, scale = float(x.mean()), float(x.std())
    xt = torch.as_tensor((x - mean) / scale, dtype=torch.float32)
    yt = torch.as_tensor(y)
    cfg = {"in_channels": 1, "n_samples": N, "n_classes": CLASSES} | ({"n_features": 4} if arch == "cnn_anfis" else {})
    module = SignalModule(arch, cfg, lr=3e-3 if arch == "cnn_anfis" else 1e-3).prepare(xt, yt, 64)
    loader = torch.utils.data.DataLoader(torch.utils.data.TensorDataset(xt, yt), batch_size=64, shuffle=True,
                                         generator=torch.Generator().manual_seed(0))
    _quiet_trainer(1).fit(module, loader)  # warm-up epoch
    t0 = time.perf_counter()
    _quiet_trainer(TIMED_EPOCHS).fit(module, loader)
    return len(y) * TIMED_EPOCHS / (time.perf_counter() - t0), module, mean, scale


def _signal_payload(module, mean: float, scale: float) -> dict:
    from gearnet.models.deep.cnn import network_to_dict

    return {"signal_model": network_to_dict(module.net), "channels": ["y1"], "channel_indices": [0],
            "class_names": [f"c{i}" for i in range(CLASSES)], "fs_hz": 25600.0, "segment_samples": N,
            "input": {"kind": "raw", "n_revs": None, "shaft_hz": None, "gear_settings": None},
            "input_mean": [mean], "input_scale": [scale]}


def _inference(pipe, export, W: np.ndarray) -> dict[str, float]:
    rates = {}
    Wt = torch.as_tensor(W)
    with torch.no_grad():
        rates["eager"] = _rate(lambda: pipe(Wt), len(W))
    with tempfile.TemporaryDirectory() as tmp:
        ts = torch.jit.load(str(export(pipe, pathlib.Path(tmp) / "m.pt", "torchscript")))
        with torch.no_grad():
            rates["TorchScript"] = _rate(lambda: ts(Wt), len(W))
        import onnxruntime as ort

        so = ort.SessionOptions()
        so.intra_op_num_threads = so.inter_op_num_threads = 1
        sess = ort.InferenceSession(str(export(pipe, pathlib.Path(tmp) / "m.onnx", "onnx")), so,
                                    providers=["CPUExecutionProvider"])
        rates["ONNX Runtime"] = _rate(lambda: sess.run(None, {"windows": W}), len(W))
    return rates


def main() -> None:

    from gearnet.training.log_noise import quiet_lightning

    torch.set_num_threads(1)
    with quiet_lightning():
        _main()


def _main() -> None:
    from gearnet.deploy.export import export_pipeline
    from gearnet.deploy.pipeline import GearnetPipeline
    from gearnet.deploy.signal_pipeline import SignalPipeline, export_signal_pipeline

    x, y = _windows(N_TRAIN, 0)
    W, _ = _windows(BATCH, 1)
    print(f"{N_TRAIN} training windows of 1 x {N} samples, {CLASSES} classes; inference batch {BATCH}; 1 thread, CPU")
    fit_s, payload, anfis_epoch = _indicator_pipeline(x, y)
    train = {"anfis": (anfis_epoch, fit_s)}
    pipes = {"anfis": (GearnetPipeline(payload).eval(), export_pipeline)}
    for arch in ("cnn_anfis", "cnn"):
        rate, module, mean, scale = _signal(arch, x, y)
        train[arch] = (rate, N_TRAIN * EPOCHS[arch] / rate)
        pipes[arch] = (SignalPipeline(_signal_payload(module, mean, scale)), export_signal_pipeline)
    base_rate, base_fit = train["anfis"]
    print("training (windows x epochs / s; default fit of these windows):")
    for name, (rate, fit) in train.items():
        print(f"  {name:10s} {rate:9.0f} windows/s  x{rate / base_rate:7.3f} vs anfis   "
              f"{EPOCHS[name]:3d}-epoch fit {fit:7.1f} s  x{fit / base_fit:6.1f} the anfis fit")
    print("inference, raw windows -> probabilities (windows/s/core):")
    inf = {name: _inference(p, ex, W) for name, (p, ex) in pipes.items()}
    for name, rates in inf.items():
        cells = "  ".join(f"{k} {v:8.0f} (x{v / inf['anfis'][k]:.3f})" for k, v in rates.items())
        print(f"  {name:10s} {cells}")


if __name__ == "__main__":
    main()
