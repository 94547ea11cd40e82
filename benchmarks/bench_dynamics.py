"""Dynamics benchmark: naive solve_ivp baseline vs the lock-step fast path, and the paper-size
dataset (6 classes x 533 segments x 0.1 s) through `generate` with 2 processes.

Baseline (PHYSICS_FACTS section 6): solve_ivp BDF at scipy's default tolerances (rtol 1e-3,
atol 1e-6, the ode15s defaults), one signal at a time, Python right-hand side, no Jacobian,
run on a short span and scaled to CPU seconds per simulated second.
"""

from __future__ import annotations

import os
import pathlib
import resource
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from gearnet.physics import mesh_stiffness  # noqa: E402
from gearnet.physics.dynamics import (  # noqa: E402
    FastSolver,
    GearboxModel,
    StiffnessTable,
    antialias_decimate,
    quantize_phase,
    simulate_reference,
)

FS_INT = 102400.0


def main(baseline_s: float = 0.03) -> None:
    model = GearboxModel()
    table = StiffnessTable.from_curve(mesh_stiffness("healthy", points_per_rev=7600))
    ph = quantize_phase(1.0, 1200.0, FS_INT)
    # -- naive baseline -----------------------------------------------------------------------
    n = int(baseline_s * FS_INT)
    c0 = time.process_time()
    w0 = time.perf_counter()
    simulate_reference(model, table, speed_rpm=1200.0, load_nm=11.0, phase_rad=ph, n_samples=n,
                       fs_internal_hz=FS_INT, method="BDF", rtol=1e-3, atol=1e-6, jac=False)
    base_cpu = (time.process_time() - c0) / baseline_s
    base_wall = (time.perf_counter() - w0) / baseline_s
    print(f"naive baseline (BDF defaults, {baseline_s} s span): {base_cpu:.1f} CPU s / {base_wall:.1f} "
          f"wall s per simulated second")
    # -- fast path: 41 runs of 1.3 s in lock-step (one class of the default dataset) ------------
    solver = FastSolver(model, FS_INT, 1.2e9)
    n_runs, dur = 41, 1.3
    phases = np.random.default_rng(0).uniform(0, 2 * np.pi, n_runs)
    c0 = time.process_time()
    w0 = time.perf_counter()
    solver.simulate(table, speed_rpm=1200.0, load_nm=11.0, phase_rad=phases, n_steps=int(dur * FS_INT))
    fast_cpu = (time.process_time() - c0) / (n_runs * dur)
    fast_wall = (time.perf_counter() - w0) / (n_runs * dur)
    print(f"fast path ({n_runs} runs x {dur} s lock-step): {fast_cpu * 1e3:.2f} CPU ms / "
          f"{fast_wall * 1e3:.2f} wall ms per simulated second")
    print(f"speed-up vs naive: {base_cpu / fast_cpu:.0f}x CPU, {base_wall / fast_wall:.0f}x wall")
    # -- accuracy vs tight reference (0.05 s, healthy and broken) ------------------------------
    for fault in ("healthy", "broken"):
        t = StiffnessTable.from_curve(mesh_stiffness(fault, points_per_rev=7600))
        p = quantize_phase(2 * np.pi - 0.25, 1200.0, FS_INT)
        m = int(0.05 * FS_INT)
        a = solver.simulate(t, speed_rpm=1200.0, load_nm=11.0, phase_rad=[p], n_steps=m)["accel"][0]
        r = simulate_reference(model, t, speed_rpm=1200.0, load_nm=11.0, phase_rad=p, n_samples=m,
                               fs_internal_hz=FS_INT, rtol=1e-10)
        da, dr = antialias_decimate(a, 4)[40:-40], antialias_decimate(r, 4)[40:-40]
        err = np.sqrt(np.mean((da - dr) ** 2) / np.mean(dr**2))
        print(f"accuracy {fault}: relative RMS error {err:.2e} (25.6 kHz output, vs LSODA rtol 1e-10)")
    # -- paper-size dataset --------------------------------------------------------------------
    from omegaconf import OmegaConf

    from gearnet.config import compose
    from gearnet.physics.generator import GeneratorConfig, generate

    cfg = compose(["data.n_jobs=2"])
    gen = GeneratorConfig.from_config(OmegaConf.to_container(cfg.data, resolve=True),
                                      OmegaConf.to_container(cfg.physics, resolve=True), cfg.seed)
    with tempfile.TemporaryDirectory() as d:
        out = pathlib.Path(d) / "paper.h5"
        w0 = time.perf_counter()
        generate(gen, out, progress=False)
        wall = time.perf_counter() - w0
        n_seg = 6 * gen.segments_per_class
        size = out.stat().st_size
    peak_self = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    peak_child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"paper-size dataset ({n_seg} segments, n_jobs=2): {wall:.1f} s wall, "
          f"{n_seg / wall:.0f} segments/s, {size / 1e6:.0f} MB; peak RSS main {peak_self:.0f} MiB, "
          f"largest worker {peak_child:.0f} MiB")
    print(f"naive estimate for the same signal: {base_cpu * n_seg * 0.1 / 3600:.2f} CPU hours")


if __name__ == "__main__":
    main()
