"""Dynamics benchmark: naive solve_ivp baseline vs the lock-step fast path, and the paper-size
dataset (6 classes x 533 segments x 0.1 s) through `generate` with 2 processes.

Fast path: the periodic one-revolution-map path (the default at 1200 rpm) and the lock-step
fallback (any speed), both on one class of the default dataset (41 runs x 1.3 s).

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
    design_antialias_fir,
    quantize_phase,
    simulate_reference,
    triangle_average,
)

FS_INT = 102400.0


def _timed(fn, repeats: int) -> tuple[float, float]:
    """Median CPU and wall seconds of ``repeats`` calls."""
    cpu, wall = [], []
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return float(np.median(cpu)), float(np.median(wall))


def main(baseline_s: float = 0.03, repeats: int = 5) -> None:
    model = GearboxModel()
    table = StiffnessTable.from_curve(mesh_stiffness("healthy", points_per_rev=7600))
    ph = quantize_phase(1.0, 1200.0, FS_INT)
    # -- naive baseline -----------------------------------------------------------------------
    n = int(baseline_s * FS_INT)
    base_cpu, base_wall = _timed(lambda: simulate_reference(
        model, table, speed_rpm=1200.0, load_nm=11.0, phase_rad=ph, n_samples=n,
        fs_internal_hz=FS_INT, method="BDF", rtol=1e-3, atol=1e-6, jac=False), 3)
    base_cpu, base_wall = base_cpu / baseline_s, base_wall / baseline_s
    print(f"naive baseline (BDF defaults, {baseline_s} s span, median of 3): {base_cpu:.1f} CPU s / "
          f"{base_wall:.1f} wall s per simulated second")
    # -- fast path: 41 runs of 1.3 s (+ 0.12 s settling) of one class, as the generator does ----
    solver = FastSolver(model, FS_INT, 1.2e9)
    n_runs, dur = 41, 1.3
    phases = np.random.default_rng(0).uniform(0, 2 * np.pi, n_runs)
    n_steps = int(dur * FS_INT)
    sim_s = n_runs * dur
    res = {}
    for method, reps in (("periodic", repeats), ("lockstep", 3)):
        def run(method=method):
            return solver.simulate(table, speed_rpm=1200.0, load_nm=11.0, phase_rad=phases,
                                   n_steps=n_steps, method=method, outputs=("pinion_y",))
        run()  # warm-up
        cpu, wall = _timed(run, reps)
        res[method] = (cpu / sim_s, wall / sim_s)
        print(f"fast path, {method} ({n_runs} runs x {dur} s, median of {reps}): "
              f"{cpu / sim_s * 1e3:.3f} CPU ms / {wall / sim_s * 1e3:.3f} wall ms per simulated second")
    for method, (cpu, wall) in res.items():
        print(f"speed-up vs naive, {method}: {base_cpu / cpu:.0f}x CPU, {base_wall / wall:.0f}x wall")
    p = solver.simulate(table, speed_rpm=1200.0, load_nm=11.0, phase_rad=phases[:4], n_steps=n_steps,
                        method="periodic")["accel"]
    s = solver.simulate(table, speed_rpm=1200.0, load_nm=11.0, phase_rad=phases[:4], n_steps=n_steps,
                        method="lockstep")["accel"]
    print(f"periodic vs lockstep (4 runs x 1.3 s): max |difference| / max |accel| = "
          f"{np.abs(p - s).max() / np.abs(s).max():.1e}")
    # -- accuracy vs tight reference (0.05 s, healthy and broken) ------------------------------
    taps = design_antialias_fir(4, triangle=True)
    for fault in ("healthy", "broken"):
        t = StiffnessTable.from_curve(mesh_stiffness(fault, points_per_rev=7600))
        p = quantize_phase(2 * np.pi - 0.25, 1200.0, FS_INT)
        m = int(0.05 * FS_INT)
        o = solver.simulate(t, speed_rpm=1200.0, load_nm=11.0, phase_rad=[p], n_steps=m + 1,
                            outputs=("accel", "pinion_y"))
        r, xr = simulate_reference(model, t, speed_rpm=1200.0, load_nm=11.0, phase_rad=p,
                                   n_samples=m + 1, fs_internal_hz=FS_INT, rtol=1e-10,
                                   return_states=True)
        e = slice(40, -40)
        da, dr = antialias_decimate(o["accel"][0], 4)[e], antialias_decimate(r, 4)[e]
        ta = antialias_decimate(triangle_average(o["pinion_y"][0], 1 / FS_INT), 4, taps)[e]
        tr = antialias_decimate(triangle_average(xr[:, 0], 1 / FS_INT), 4, taps)[e]
        err = np.sqrt(np.mean((da - dr) ** 2) / np.mean(dr**2))
        err_t = np.sqrt(np.mean((ta - tr) ** 2) / np.mean(tr**2))
        print(f"accuracy {fault}: relative RMS error {err:.2e} (point y1'') / {err_t:.2e} "
              f"(triangle-averaged y1'', the generator's output), 25.6 kHz, vs LSODA rtol 1e-10")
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
