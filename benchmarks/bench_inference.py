"""Inference throughput: raw windows -> class probabilities, and ``gearnet predict`` end to end.

Pipeline of a SpectraQuest-sized checkpoint as ``train.py`` writes it: 4 channels x 2048-sample
windows, 6 Fisher-selected indicators (kurtosis and crest factor of a1, RMS and skewness of a2,
std of a3, impulse factor of a4), the default quantile scaling, the training range for the domain
guard, ANFIS (grid, 2 MFs per input = 64 rules).  Everything on one thread
(``torch.set_num_threads(1)``, ONNX Runtime ``intra_op_num_threads=1``, ``OMP_NUM_THREADS=1``
for the ``gearnet predict`` process), so the figures are windows per second per core.

Printed, all measured in this run (modes interleaved round by round, median of the rounds: the
machine is shared):

- the bound: one plain pass over the windows, ``x.square().sum(-1)``, measured two ways, because
  its 16 MB temporary decides its speed: written into fresh pages every call (the kernel maps and
  zeroes each page on first touch: what a new large tensor costs whenever the allocator returns
  it to the system; the issue's "4.9 ns per sample, about 25 000 windows/s", to which its "0.4 of
  one plain pass" = 10 000 windows/s refers), and written into a buffer kept between calls (the
  arithmetic and memory traffic alone; several times faster).  Plain ``x.square().sum(-1)`` gets
  either, depending on the allocator's state (glibc's mmap threshold), so neither is left to chance;
- a per-window NumPy loop computing the same six features, the same quantile map
  (``FeatureScaler.transform``) and the same ANFIS (the baseline; checked to agree);
- the eager pipeline and the exported TorchScript and ONNX graphs at batch 1, 32 and 256, every
  batch size over the same 256 windows (calls of 1, 32 or 256 windows; no mode re-reads a small
  subset that stays in the cache)
  (targets: exported >= 10 000 windows/s/core at its best batch and no slower at 256 than at 32;
  eager >= 5000);
- the stages of the exported graphs (indicators; + scaling; + model), from graphs exported up
  to each stage, at batch 256;
- ``gearnet predict`` end to end on a CSV recording of ``GEARNET_BENCH_PREDICT_MB`` MB (default
  100): the whole command (process start, torch import, files in, JSON lines out) in windows/s/core,
  and its stages in process (read, windowing, indicators, scaling, model, flat check, guard,
  records, output); target: predicting takes no longer than reading and parsing the file.
"""

from __future__ import annotations

import argparse
import mmap
import os
import pathlib
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np
import torch

C, S = 4, 2048
BATCHES = (1, 32, 256)
MASK = [[0, 4], [0, 5], [1, 3], [1, 2], [2, 1], [3, 10]]  # kurt a1, CF a1, RMS a2, skew a2, std a3, IF a4
ROUNDS = 5
ROUND_S = 0.25


def _signals(n: int, broken: bool, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(S)
    x = rng.normal(size=(n, C, S)) + np.sin(2 * np.pi * t / 37.0)
    if broken:
        x[:, 0, ::61] += 6.0
        x[:, 1] *= 1.5
    return x


def _payload() -> dict:
    from gearnet.features.indicators import INDICATORS, compute_indicators
    from gearnet.features.standardize import FeatureScaler, training_feature_stats
    from gearnet.models.anfis.layer import ANFISLayer

    W = np.concatenate([_signals(200, False, 1), _signals(200, True, 2)])
    y = np.repeat([0, 1], 200)
    F = compute_indicators(W)
    Fm = np.stack([F[:, c, i] for c, i in MASK], 1)
    names = [f"a{c + 1}:{INDICATORS[i]}" for c, i in MASK]
    scaler = FeatureScaler("quantile").fit(Fm, names)
    X = torch.as_tensor(scaler.transform(Fm))
    layer = ANFISLayer(len(MASK), 2, n_mfs=2).init_from_data(X)
    T = torch.nn.functional.one_hot(torch.as_tensor(y), 2).double()
    theta = torch.linalg.lstsq(layer.design_matrix(X), T, driver="gelsd").solution
    with torch.no_grad():
        layer.consequents.copy_(theta.T.reshape(2, layer.n_rules, len(MASK) + 1))
    return {
        "anfis": layer.to_dict(), "channels": ["a1", "a2", "a3", "a4"], "channel_indices": [0, 1, 2, 3],
        "store_channels": ["a1", "a2", "a3", "a4"], "indicator_settings": {}, "mask": MASK,
        "feature_names": names, "feature_mean": scaler.center_.tolist(), "feature_scale": scaler.scale_.tolist(),
        "scaling": scaler.state_dict(), "feature_stats": training_feature_stats(X.numpy()),
        "class_names": ["healthy", "broken"], "fs_hz": 1.0, "segment_samples": S,
        "output_mode": "classification", "class_codes": None, "task": "detection",
    }


def _numpy_window(x: np.ndarray, p: dict) -> np.ndarray:
    """Baseline: one window [C, S] -> probabilities, plain NumPy, the six features directly."""
    a1, a2, a3, a4 = x
    d1 = a1 - a1.mean()
    d2 = a2 - a2.mean()
    f = np.array([[
        np.mean(d1**4) / np.mean(d1**2) ** 2,
        np.abs(a1).max() / np.sqrt(np.mean(a1 * a1)),
        np.sqrt(np.mean(a2 * a2)),
        np.mean(d2**3) / np.mean(d2**2) ** 1.5,
        np.std(a3, ddof=1),
        np.abs(a4).max() / np.mean(np.abs(a4)),
    ]])
    z = p["scaler"].transform(f)[0]
    logmu = -0.5 * ((z[:, None] - p["c"]) / p["sig"]) ** 2  # [n, M]
    logw = logmu[np.arange(z.size)[:, None], p["rule_mf"]].sum(0)  # rule_mf [n, R] -> [R]
    w = np.exp(logw - logw.max())
    wbar = w / w.sum()
    out = (p["cons"] @ np.append(z, 1.0) * wbar).sum(1)  # [O, R] -> [O]
    e = np.exp(out - out.max())
    return e / e.sum()


def _interleaved(fns: dict, rounds: int = ROUNDS, round_s: float = ROUND_S) -> dict[str, float]:
    """Windows per second of each ``name -> (fn, windows per call)``: every mode runs for
    ``round_s`` in each of ``rounds`` rounds (modes interleaved), median over the rounds."""
    for fn, _ in fns.values():
        fn()  # warm-up
    rates: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(rounds):
        for name, (fn, n) in fns.items():
            reps, t0 = 0, time.perf_counter()
            while True:
                fn()
                reps += 1
                dt = time.perf_counter() - t0
                if dt >= round_s:
                    break
            rates[name].append(reps * n / dt)
    return {k: float(np.median(v)) for k, v in rates.items()}


def _chunks(W, bs: int):
    """All of ``W`` as calls of ``bs`` windows (every batch size reads the same windows)."""
    parts = [W[i : i + bs] for i in range(0, len(W), bs)]
    return parts, sum(len(p) for p in parts)


def _plain_pass_fresh_pages(x: torch.Tensor) -> torch.Tensor:
    """``x.square().sum(-1)`` with the square written into a new anonymous mapping (fresh pages:
    mapped and zeroed by the kernel on first touch), whatever the allocator would have done."""
    mm = mmap.mmap(-1, x.numel() * x.element_size())
    buf = torch.frombuffer(mm, dtype=x.dtype).view(x.shape)
    return torch.square(x, out=buf).sum(-1)


def _ort_session(path):
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    so.inter_op_num_threads = 1
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


class _Upto(torch.nn.Module):
    """The pipeline up to a stage: ``indicators`` (raw model inputs), ``scaling``, or all."""

    def __init__(self, pipe, upto: str) -> None:
        super().__init__()
        self.pipe, self.upto = pipe, upto

    def forward(self, x):
        f = self.pipe.raw_inputs(x)
        if self.upto == "indicators":
            return f
        z = self.pipe.scaling(f)
        return z if self.upto == "scaling" else self.pipe.head(z)


def _exported_stages(pipe, W, tmp: pathlib.Path) -> dict[str, dict[str, float]]:
    """Windows/s of the TorchScript and ONNX graphs exported up to each stage (batch of W)."""
    from gearnet.deploy.export import chunked_graph, export_chunk, export_onnx_chunked

    example = torch.as_tensor(W[:2])
    Wt = torch.as_tensor(W)
    fns, out = {}, {"TorchScript": {}, "ONNX": {}}
    for upto in ("indicators", "scaling", "model"):
        graph = chunked_graph(_Upto(pipe, upto), example, export_chunk(pipe))
        fns[("TorchScript", upto)] = (lambda g=graph: g(Wt), len(W))
        try:  # the graph export_pipeline writes (a Scan over the slices of this batch)
            path = tmp / f"upto_{upto}.onnx"
            export_onnx_chunked(_Upto(pipe, upto), example, path, export_chunk(pipe), 17, "out")
            sess = _ort_session(path)
            fns[("ONNX", upto)] = (lambda s=sess: s.run(None, {"windows": W}), len(W))
        except ImportError:
            pass
    with torch.no_grad():
        rates = _interleaved(fns, rounds=3)
    for (fmt, upto), r in rates.items():
        out[fmt][upto] = r
    return out


def _write_csv(path: pathlib.Path, megabytes: float) -> int:
    """A 4-channel CSV recording of about ``megabytes`` MB (header a1..a4); returns its windows."""
    rows_per_mb = 1e6 / 40.0  # "%.6g" x 4 columns, ~40 bytes a row
    n = int(megabytes * rows_per_mb)
    rng = np.random.default_rng(5)
    t = np.arange(n)
    x = rng.normal(size=(n, C)) + np.sin(2 * np.pi * t / 37.0)[:, None]
    x[::61, 0] += 6.0 * (t[::61] // (20 * S) % 2)  # broken-tooth stretches
    with open(path, "w") as fh:
        fh.write("a1,a2,a3,a4\n")
        np.savetxt(fh, x, delimiter=",", fmt="%.6g")
    return n // S


def _predict_args(ckpt, csv, out):
    from gearnet.commands import predict

    parser = argparse.ArgumentParser()
    predict.add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["predict", "--checkpoint", str(ckpt), str(csv), "--out", str(out), "--overwrite"])


def predict_main(payload: dict, tmp: pathlib.Path) -> None:
    """``gearnet predict`` on a large CSV: the whole command, then its stages in process."""
    from gearnet.commands import predict
    from gearnet.utils.timing import StageTimer

    mb = float(os.environ.get("GEARNET_BENCH_PREDICT_MB", "100"))
    ckpt, csv, out = tmp / "bench.ckpt", tmp / "recording.csv", tmp / "predictions.jsonl"
    torch.save({"state_dict": {}, "gearnet": payload}, ckpt)
    t0 = time.perf_counter()
    n_win = _write_csv(csv, mb)
    size_mb = csv.stat().st_size / 1e6
    print(f"\ngearnet predict end to end: {size_mb:.0f} MB CSV, {n_win} windows of 4 x {S} "
          f"(written in {time.perf_counter() - t0:.1f} s)")
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "gearnet.cli", "predict", "--checkpoint", str(ckpt), str(csv),
           "--out", str(out), "--overwrite"]
    walls = []
    for _ in range(2):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        walls.append(time.perf_counter() - t0)
    wall = min(walls)
    lines = sum(1 for _ in open(out))
    print(f"  whole command (process start, imports, read, predict, {lines} JSON lines): {wall:.2f} s "
          f"= {n_win / wall:.0f} windows/s/core")
    timers = []
    for _ in range(2):
        timer = StageTimer()
        predict.run(_predict_args(ckpt, csv, out), timer=timer)
        timers.append(timer)
    best = min(timers, key=StageTimer.total)
    total = best.total()
    print(f"  in process, stage by stage ({n_win} windows; best of 2):")
    print(f"    {'stage':12s} {'s':>8s} {'us/window':>10s} {'share':>7s}")
    for name, sec in best.seconds.items():
        print(f"    {name:12s} {sec:8.3f} {sec / n_win * 1e6:10.1f} {sec / total:7.1%}")
    read = best.seconds.get("read", 0.0)
    rest = total - read
    print(f"    {'all':12s} {total:8.3f} {total / n_win * 1e6:10.1f}")
    print(f"  predict after reading: {rest:.2f} s, {n_win / rest:.0f} windows/s/core; read and parse: {read:.2f} s "
          f"(RATIO predict / read {rest / read:.2f}, target <= 1: {'met' if rest <= read else 'NOT met'})")


def main() -> None:
    from gearnet.deploy.export import export_pipeline
    from gearnet.deploy.pipeline import GearnetPipeline
    from gearnet.features.standardize import FeatureScaler

    warnings.simplefilter("ignore", DeprecationWarning)
    torch.set_num_threads(1)
    payload = _payload()
    pipe = GearnetPipeline(payload).eval()
    B = max(BATCHES)
    W = np.concatenate([_signals(B // 2, False, 3), _signals(B // 2, True, 4)])
    Wt = torch.as_tensor(W)
    ref = pipe.predict_proba(W)
    L = pipe.layer
    nparams = {
        "scaler": FeatureScaler.from_state_dict(payload["scaling"]),
        "c": L.centres.detach().numpy(), "sig": np.exp(L.log_sigma.detach().numpy()),
        "rule_mf": L.rule_mf.numpy().T, "cons": L.consequents.detach().numpy(),
    }
    n_base = 64
    base = np.stack([_numpy_window(w, nparams) for w in W[:n_base]])
    print(f"pipeline: {C} channels x {S} samples, {len(MASK)} features, quantile scaling, {L.n_rules} rules; 1 thread")
    print(f"numpy baseline vs pipeline: max |dp| = {np.abs(base - ref[:n_base]).max():.1e}")

    kept = torch.empty_like(Wt)
    fresh_name, kept_name = "plain pass, fresh pages (the issue's bound)", "plain pass into a kept buffer"
    fns = {fresh_name: (lambda: _plain_pass_fresh_pages(Wt), B),
           kept_name: (lambda: torch.square(Wt, out=kept).sum(-1), B),
           "numpy per-window loop (baseline)": (lambda: [_numpy_window(w, nparams) for w in W[:n_base]], n_base)}
    for bs in BATCHES:
        parts, n = _chunks(Wt, bs)
        fns[f"eager pipeline, batch {bs}"] = (lambda p=parts: [pipe(c) for c in p], n)
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = pathlib.Path(tmpdir)
        ts = torch.jit.load(str(export_pipeline(pipe, tmp / "m.pt", "torchscript")))
        with torch.no_grad():
            diff_ts = (ts(Wt) - torch.as_tensor(ref)).abs().max().item()
        for bs in BATCHES:
            parts, n = _chunks(Wt, bs)
            fns[f"exported TorchScript, batch {bs}"] = (lambda p=parts: [ts(c) for c in p], n)
        diff_onnx = None
        try:
            sess = _ort_session(export_pipeline(pipe, tmp / "m.onnx", "onnx"))
            diff_onnx = np.abs(sess.run(None, {"windows": W})[0] - ref).max()
            for bs in BATCHES:
                parts, n = _chunks(W, bs)
                fns[f"exported ONNX (onnxruntime), batch {bs}"] = (
                    lambda p=parts: [sess.run(None, {"windows": c}) for c in p], n)
        except ImportError:
            pass
        print(f"exported vs eager: TorchScript max |dp| = {diff_ts:.1e}"
              + (f", ONNX max |dp| = {diff_onnx:.1e}" if diff_onnx is not None else " (onnxruntime not installed)"))
        with torch.no_grad():
            rates = _interleaved(fns)
        bound, bound_kept = rates[fresh_name], rates[kept_name]
        b = rates["numpy per-window loop (baseline)"]
        print(f"the bound: x.square().sum(-1) over {B} windows of {C} x {S} float64: "
              f"{1e9 / (bound * C * S):.2f} ns/sample "
              f"with fresh pages, {1e9 / (bound_kept * C * S):.2f} ns/sample into a kept buffer")
        for name, r in rates.items():
            print(f"  {name:44s} {r:9.0f} windows/s/core   x{r / b:6.1f} vs baseline   {r / bound:5.2f} of the bound "
                  f"({r / bound_kept:4.2f} of the kept-buffer pass)")
        for fmt in ("TorchScript", "ONNX (onnxruntime)"):
            got = {bs: rates.get(f"exported {fmt}, batch {bs}") for bs in BATCHES}
            if None in got.values():
                continue
            best = max(got.values())
            print(f"RATIO exported {fmt}: best {best:.0f} windows/s/core = {best / bound:.2f} of the bound "
                  f"(fresh pages; {best / bound_kept:.2f} of the kept-buffer pass) "
                  f"(target >= 10000: {'met' if best >= 10_000 else 'NOT met'}); batch 256 / batch 32 = "
                  f"{got[256] / got[32]:.2f} (target >= 1: {'met' if got[256] >= got[32] else 'NOT met'})")
        eager = max(rates[f"eager pipeline, batch {bs}"] for bs in BATCHES)
        print(f"RATIO eager pipeline: best {eager:.0f} windows/s/core (target >= 5000: "
              f"{'met' if eager >= 5000 else 'NOT met'})")

        stages = _exported_stages(pipe, W, tmp)
        print(f"\nexported graphs up to each stage, batch {B} (us per window; a stage = the difference):")
        for fmt, r in stages.items():
            if not r:
                continue
            us = {k: 1e6 / v for k, v in r.items()}
            print(f"  {fmt:12s} indicators {us['indicators']:6.1f}   scaling {us['scaling'] - us['indicators']:+6.1f}"
                  f"   model {us['model'] - us['scaling']:+6.1f}   all {us['model']:6.1f}")
        predict_main(payload, tmp)


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    main()
