"""Throughput of the 13 indicators (``make bench BENCH=features``).

Synthetic float32 segments of 2560 samples (noise + impulses + a tone), generated chunk by chunk
so memory stays bounded.  Default 20 000 segments (``GEARNET_BENCH_FULL=1`` or ``--full``: the
100 000 of the issue; ``GEARNET_BENCH_SEGMENTS=n`` any count); torch on ``GEARNET_BENCH_THREADS``
threads (default 1), on ``GEARNET_BENCH_DEVICE`` (default ``cpu``; e.g. ``cuda``).  Printed, all measured in this run:

- first use: a fresh process with empty numba and torch-inductor caches imports gearnet.features
  and computes the indicators of 8 segments (there is nothing to compile; target < 10 s);
- the default path, :func:`gearnet.features.compute_indicators` (the one training, predict and
  export use), and one plain pass over the same chunks, ``x.square().sum(-1)``, interleaved
  ``REPEATS`` times per chunk (medians per chunk, summed over the chunks) -> rate ratio (target
  >= 0.5).  The plain pass's 42 MB temporary is larger than glibc's largest mmap threshold
  (32 MB), so it lands in fresh pages every call (mapped and zeroed on first touch: the issue's
  definition of the pass); the same pass into a buffer kept between calls is printed beside it
  (the arithmetic and memory traffic alone, for reference; the target is against the first);
- a per-segment numpy/scipy.stats loop on a subset, scaled to the full count -> speed-up ratio
  (target >= 20x);
- what each indicator costs: the default path on one chunk asked for subsets of the indicators
  (``indicators=``: only the terms they need are formed), CPU time of this thread, median of
  ``BREAKDOWN_REPEATS``, beside the plain pass on the same chunk;
- the 8 TSA gear metrics (``features.set=gear``, :func:`gearnet.features.compute_gear_metrics`) on
  ``GEARNET_BENCH_GEAR_SEGMENTS`` (default 4000) windows of 0.1 s at 25.6 kHz, once at one shaft
  speed (20 Hz) and once with 16 runs of different speeds (20 to 20.8 Hz), against the per-window
  numpy/scipy reference (:func:`gearnet.features.gear_metrics.gear_metrics_reference`: numpy sinc
  interpolation, ``np.fft``, ``scipy.signal.hilbert``, ``scipy.stats``) on a subset, scaled ->
  speed-up ratio (target >= 20x).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy.stats
import torch

from gearnet.features import compute_indicators
from gearnet.features.indicators import INDICATORS, IndicatorWorkspace

SAMPLES = 2560
CHUNK = 4096
REPEATS = 3


def _chunk(i: int, n: int, device: str = "cpu") -> torch.Tensor:
    g = torch.Generator().manual_seed(1000 + i)
    x = torch.randn(n, 1, SAMPLES, generator=g)
    t = torch.arange(SAMPLES, dtype=torch.float32)
    x += 2.0 * torch.sin(2 * torch.pi * 0.0213 * t)
    hits = torch.rand(n, 1, SAMPLES, generator=g) < 0.002
    x = torch.where(hits, x * 15, x)
    return x.contiguous().to(device)


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def _numpy_loop(x: np.ndarray) -> np.ndarray:
    out = np.empty((x.shape[0], 13))
    for i, s in enumerate(x[:, 0].astype(np.float64)):
        rms = np.sqrt(np.mean(s * s))
        a = np.mean(np.abs(s))
        p = np.max(np.abs(s))
        sr = np.mean(np.sqrt(np.abs(s))) ** 2
        psi = s[1:-1] ** 2 - s[:-2] * s[2:]
        out[i] = (np.mean(s), np.std(s, ddof=1), scipy.stats.skew(s), rms,
                  scipy.stats.kurtosis(s, fisher=False), p / rms, scipy.stats.entropy(s * s), rms / a,
                  scipy.stats.kurtosis(psi, fisher=False), p / sr, p / a, sr, a)
    return out


_FIRST_USE = """
import time
t0 = time.perf_counter()
import torch
from gearnet.features import compute_indicators
from gearnet.features.indicators import IndicatorWorkspace
t1 = time.perf_counter()
x = torch.randn(8, 1, 2560)
f = compute_indicators(x)
t2 = time.perf_counter()
print(f"{t1 - t0:.3f} {t2 - t1:.3f} {bool(torch.isfinite(f).all())}")
"""


def first_use() -> tuple[float, float, bool]:
    """(import s, first call s, finite) in a fresh process whose numba and inductor caches are empty."""
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": os.path.join(tmp, "numba"),
               "TORCHINDUCTOR_CACHE_DIR": os.path.join(tmp, "inductor"), "OMP_NUM_THREADS": "1"}
        out = subprocess.run([sys.executable, "-c", _FIRST_USE], env=env, check=True, capture_output=True,
                             text=True).stdout.split()
    return float(out[0]), float(out[1]), out[2] == "True"


def main() -> None:
    full = "--full" in sys.argv or os.environ.get("GEARNET_BENCH_FULL") == "1"
    n_seg = int(os.environ.get("GEARNET_BENCH_SEGMENTS", 100_000 if full else 20_000))
    threads = int(os.environ.get("GEARNET_BENCH_THREADS", "1"))
    device = os.environ.get("GEARNET_BENCH_DEVICE", "cpu")
    torch.set_num_threads(threads)
    print(f"{n_seg} segments x {SAMPLES} samples, float32, device {device}, torch threads = {threads}"
          + ("" if full else "  (set GEARNET_BENCH_FULL=1 for 100 000)"))
    sizes = [min(CHUNK, n_seg - i) for i in range(0, n_seg, CHUNK)]

    t_import, t_first, finite = first_use()
    print(f"first use in a fresh process, empty numba/inductor caches: import {t_import:.1f} s, first call "
          f"{t_first:.2f} s (nothing to compile; target < 10 s: {'met' if t_first < 10 else 'NOT met'}); "
          f"output finite: {finite}")
    workspace = IndicatorWorkspace()  # as compute_split_features: buffers kept from chunk to chunk
    compute_indicators(_chunk(0, 300, device), workspace=workspace)
    _sync(device)

    # per chunk: the plain pass and the default path REPEATS times, interleaved on the same
    # tensor (the machine is shared: medians per chunk, and the ratio of each interleaved pair)
    t_plain = t_ind = t_kept = 0.0
    kept = torch.zeros(CHUNK, 1, SAMPLES, device=device)  # pages touched once, here
    pair_ratios = []
    check = None
    for i, n in enumerate(sizes):
        x = _chunk(i, n, device)
        _sync(device)
        tp, tc = [], []
        for _ in range(REPEATS):
            t = time.perf_counter()
            x.square().sum(-1)
            _sync(device)
            tp.append(time.perf_counter() - t)
            t = time.perf_counter()
            f = compute_indicators(x, workspace=workspace)
            _sync(device)
            tc.append(time.perf_counter() - t)
            pair_ratios.append(tp[-1] / tc[-1])
        t = time.perf_counter()
        torch.square(x, out=kept[:n]).sum(-1)
        _sync(device)
        t_kept += time.perf_counter() - t
        t_plain += float(np.median(tp))
        t_ind += float(np.median(tc))
        if i == 0:
            check = (x[:200].cpu().numpy(), f[:200, 0].cpu().numpy())
    n_loop = 200
    t = time.perf_counter()
    ref = _numpy_loop(check[0][:n_loop])
    t_loop = (time.perf_counter() - t) * n_seg / n_loop
    err = np.max(np.abs(check[1][:n_loop] - ref) / np.maximum(np.abs(ref), 1e-12))

    ns = n_seg * SAMPLES
    for name, tt in (("plain pass x.square().sum(-1)", t_plain), ("  the same into a kept buffer", t_kept),
                     ("indicators (the default path)", t_ind),
                     ("numpy/scipy loop (scaled)", t_loop)):
        print(f"  {name:34s} {tt:9.2f} s  {n_seg / tt:12.0f} segments/s  {tt / ns * 1e9:7.2f} ns/sample")
    print(f"max relative deviation of the default path from the numpy/scipy loop: {err:.2e}")
    print(f"RATIO speed-up vs per-segment numpy/scipy loop: {t_loop / t_ind:.1f}x (target >= 20x)")
    print(f"RATIO rate vs one plain pass: {t_plain / t_ind:.2f} (target >= 0.50; median of the "
          f"{len(pair_ratios)} interleaved pairs {np.median(pair_ratios):.2f}, range "
          f"{min(pair_ratios):.2f}-{max(pair_ratios):.2f})")
    breakdown(_chunk(0, min(CHUNK, n_seg), device), device)
    gear_main()


BREAKDOWN_REPEATS = 7
_SUBSETS = {
    "all 13": None, "mean": ["mean"], "moments to order 2 (std, rms)": ["std"],
    "moments to order 3 (skewness)": ["skewness"], "moments to order 4 (kurtosis)": ["kurtosis"],
    "|x| (s_alpha)": ["s_alpha"], "sqrt|x| (sr)": ["sr"], "entropy (with order 2)": ["entropy"],
    "TKEO kurtosis (operator_energy)": ["operator_energy"],
    "all but operator_energy": [nm for nm in INDICATORS if nm != "operator_energy"],
}


def breakdown(x: torch.Tensor, device: str) -> None:
    """ns/sample (thread CPU time) of the default path asked for subsets of the indicators."""
    n = x.numel()
    spaces = {k: IndicatorWorkspace() for k in _SUBSETS}
    times: dict[str, list[float]] = {k: [] for k in ["plain pass x.square().sum(-1)", *_SUBSETS]}
    for k, names in _SUBSETS.items():
        compute_indicators(x, workspace=spaces[k], indicators=names)  # buffers allocated
    for _ in range(BREAKDOWN_REPEATS):
        t = time.thread_time()
        x.square().sum(-1)
        _sync(device)
        times["plain pass x.square().sum(-1)"].append(time.thread_time() - t)
        for k, names in _SUBSETS.items():
            t = time.thread_time()
            compute_indicators(x, workspace=spaces[k], indicators=names)
            _sync(device)
            times[k].append(time.thread_time() - t)
    print(f"what each part costs ({x.shape[0]} segments, thread CPU time, median of {BREAKDOWN_REPEATS}):")
    for k, ts in times.items():
        print(f"  {k:34s} {np.median(ts) / n * 1e9:6.2f} ns/sample")


def gear_main() -> None:
    """The gear set against the per-window numpy loop, in the same run."""
    from gearnet.features.gear_metrics import (
        GearSettings,
        compute_gear_metrics,
        gear_metrics_reference,
    )

    n_seg = int(os.environ.get("GEARNET_BENCH_GEAR_SEGMENTS", 4000))
    fs, st = 25600.0, GearSettings()
    g = torch.Generator().manual_seed(7)
    t = torch.arange(SAMPLES, dtype=torch.float64) / fs
    x = torch.randn(n_seg, 1, SAMPLES, generator=g, dtype=torch.float64) * 0.3
    x += torch.sin(2 * torch.pi * 380.0 * t) + 0.4 * torch.sin(2 * torch.pi * 760.0 * t)
    x[:, :, ::1280] += 3.0
    speeds = {"one speed (20 Hz)": np.full(n_seg, 20.0),
              "16 runs at 20 to 20.8 Hz": np.repeat(20.0 * (1 + 0.04 * np.linspace(0, 1, 16)), -(-n_seg // 16))[:n_seg]}
    print(f"gear set: {n_seg} windows x {SAMPLES} samples (float64), {st.samples_per_rev} angle samples per revolution")
    for name, hz in speeds.items():
        compute_gear_metrics(x[:64], fs, hz[:64], st)  # warm-up
        times = []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            F = compute_gear_metrics(x, fs, hz, st)
            times.append(time.perf_counter() - t0)
        t_torch = float(np.median(times))
        n_loop = 100
        idx = np.linspace(0, n_seg - 1, n_loop).astype(int)
        t0 = time.perf_counter()
        ref = np.stack([gear_metrics_reference(x[i, 0].numpy(), fs, hz[i], st) for i in idx])
        t_loop = (time.perf_counter() - t0) * n_seg / n_loop
        err = np.max(np.abs(F[idx, 0].numpy() - ref) / np.maximum(np.abs(ref), 1e-12))
        print(f"  {name:30s} torch batched {t_torch:7.2f} s ({n_seg / t_torch:8.0f} windows/s, median of {REPEATS}); "
              f"numpy loop (scaled) {t_loop:7.2f} s ({n_seg / t_loop:6.0f} windows/s); max rel. deviation {err:.1e}")
        print(f"RATIO gear set, {name}: {t_loop / t_torch:.1f}x vs the per-window numpy loop (target >= 20x)")


if __name__ == "__main__":
    main()
