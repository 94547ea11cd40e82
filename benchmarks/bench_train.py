"""Dynamics benchmark of the gear train (:mod:`gearnet.physics.train`): ``make bench BENCH=train``.

The two-stage train of this bench: 19/48 then 23/41 spur stages (module 3.2 mm, 16 mm faces,
the default contact settings: 16.65 µm linear tip relief, 140 µm backlash), masses and inertias
from the geometry, the speed-controlled drive; 1200 rpm at the input, ``M1`` = 20 N m on the
input shaft (stage 2's pinion then carries 50.5 N m).  In one run:

1. statics: each mesh's static deflection in the train (Newton on the whole train) against the
   mesh alone with the other rigid (the single pair's nested ``brentq``, stage 2 at M1 z2/z1),
   unmodified involutes, three input angles;
2. accuracy, at 102.4 kHz (the single pair's internal rate) with one step per sample and with the
   steps per sample the train's highest mode calls for (:meth:`TrainModel.substeps_for`), and at
   the least multiple of 25.6 kHz that holds it with one step (:meth:`TrainModel.internal_factor_for`):
   the fast path's input-pinion read-out (triangle-averaged ``y''``, FIR-decimated to
   25.6 kHz, as the single pair's bench) against ``solve_ivp`` LSODA at rtol 1e-10, 20 ms:
   healthy perfect gears, a broken tooth on the input pinion, an eccentric output gear (30 µm,
   the eccentricity fault), and the worst relative RMS error over every bearing DOF;
3. speed, at the same settings: the fast path (41 runs x 1.3 s) against the naive baseline
   (``solve_ivp`` BDF at scipy's default tolerances, Python right-hand side, one signal, 4 ms) on
   the same model, timed in ``PAIRS`` back-to-back pairs, the speed-up the median of their ratios;
4. the one-stage train (the default 19/48 pair through the train's API) against the single
   pair's fast path: the largest difference of the pinion displacement, and the two kernels'
   cost on the pair (16 runs x 0.3 s, 3 back-to-back pairs);
5. the figures tests/test_gear_train.py holds to bounds: the energy balance's residual, the FM4 per
   shaft of a simulated train with and without a broken tooth on stage 2's pinion.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from gearnet.physics.contact.model import ContactSettings  # noqa: E402
from gearnet.physics.sensing.acquisition import (  # noqa: E402
    antialias_decimate,
    design_antialias_fir,
    triangle_average,
)
from gearnet.physics.train.fast import simulate_train_batch  # noqa: E402
from gearnet.physics.train.model import TrainModel, simulate_train_reference  # noqa: E402
from gearnet.physics.train.settings import StageSpec, TrainSettings  # noqa: E402

FS_INT = 102400.0  #: the single pair's internal rate (25.6 kHz x 4)
FS_OUT = 25600.0  #: the read-out's rate
LOAD_NM = 20.0
SPEED_RPM = 1200.0
PAIRS = 5
STAGES = (StageSpec(19, 48), StageSpec(23, 41))


def _train(stages=STAGES, **kw) -> TrainModel:
    return TrainModel.from_settings(TrainSettings(stages=stages, **kw))


def _readout(y: np.ndarray, taps: np.ndarray, fs_int: float, factor: int) -> np.ndarray:
    return antialias_decimate(triangle_average(y, 1.0 / fs_int), factor, taps)[..., 40:-40]


def statics() -> None:
    tm = _train(contact=ContactSettings(tip_relief_kind="none"))
    z1, z2 = STAGES[0].teeth_pinion, STAGES[0].teeth_gear
    print(f"-- static TE per mesh, {LOAD_NM:g} N m at the input, unmodified involutes", flush=True)
    for theta in (0.05, 0.2, 0.31):
        x = tm.static_state(theta, LOAD_NM)
        te = tm.mesh_deflections(x)
        th2 = tm.shaft_angles(0.0, x, 0.0, theta)[1]
        alone = [tm.meshes[0].static_deflection(theta, LOAD_NM),
                 tm.meshes[1].static_deflection(th2, LOAD_NM * z2 / z1)]
        print(f"input at {theta:.2f} rad: train {te[0] * 1e6:.5f} / {te[1] * 1e6:.5f} µm, each mesh alone "
              f"{alone[0] * 1e6:.5f} / {alone[1] * 1e6:.5f} µm (relative differences "
              f"{abs(te[0] / alone[0] - 1):.1e} / {abs(te[1] / alone[1] - 1):.1e})", flush=True)


def accuracy(span_s: float = 0.02, substeps: int = 1, factor: int = 4) -> float:
    fs_int = FS_OUT * factor
    taps = design_antialias_fir(factor, triangle=True)
    cases = (("healthy", STAGES),
             ("broken input pinion", (StageSpec(19, 48, fault="broken"), STAGES[1])),
             ("eccentric output gear", (STAGES[0], StageSpec(23, 41, fault="eccentricity",
                                                              fault_params={"runout_um": 30.0, "member": "gear"}))))
    worst = 0.0
    n = int(span_s * fs_int)
    for name, stages in cases:
        tm = _train(stages)
        phase = 6.0
        x0 = tm.static_state(phase, LOAD_NM)
        fast = simulate_train_batch(tm, speed_rpm=SPEED_RPM, load_nm=LOAD_NM, phase_rad=[phase], fs_hz=fs_int,
                                    n_steps=n, x0=x0[None], states=True, substeps=substeps).states[0]
        c0 = time.process_time()
        ref = simulate_train_reference(tm, speed_rpm=SPEED_RPM, load_nm=LOAD_NM, phase_rad=phase, n_samples=n,
                                       fs_hz=fs_int, method="LSODA", rtol=1e-10, x0=x0)
        ref_cpu = time.process_time() - c0
        a, r = _readout(fast[:, 0], taps, fs_int, factor), _readout(ref[:, 0], taps, fs_int, factor)
        err = float(np.sqrt(np.mean((a - r) ** 2) / np.mean(r**2)))
        dof = max(float(np.sqrt(np.mean((fast[:, i] - ref[:, i]) ** 2)) / np.std(ref[:, i]))
                  for i in range(2 * tm.n_stages))
        worst = max(worst, err)
        print(f"accuracy {name:22s}, {fs_int / 1e3:.1f} kHz x substeps={substeps}: input-pinion read-out {err:.2e}, "
              f"worst bearing displacement {dof:.2e} "
              f"(relative RMS, {span_s * 1e3:.0f} ms, vs LSODA rtol 1e-10, {ref_cpu:.0f} CPU s)", flush=True)
    print(f"accuracy, worst case at {fs_int / 1e3:.1f} kHz x substeps={substeps}: {worst:.2e} "
          f"(target <= 1e-3: {'met' if worst <= 1e-3 else 'NOT met'})", flush=True)
    return worst


def speed(baseline_s: float = 0.004, n_runs: int = 41, dur: float = 1.3, substeps: int = 1, factor: int = 4) -> None:
    fs_int = FS_OUT * factor
    rng = np.random.default_rng(0)
    for name, stages in (("healthy, perfect gears", STAGES),
                         ("healthy, runout on every gear",
                          (StageSpec(19, 48, runout_pinion_um=8.0, runout_gear_um=10.0, runout_phase_gear_rad=2.0),
                           StageSpec(23, 41, runout_pinion_um=9.0, runout_phase_pinion_rad=4.0,
                                     runout_gear_um=11.0)))):
        tm = _train(stages)
        phase = 6.0
        x0 = tm.static_state(phase, LOAD_NM)
        phases = rng.uniform(0, 2 * np.pi, n_runs)
        x0s = np.stack([tm.static_state(p, LOAD_NM) for p in phases])
        kw = dict(speed_rpm=SPEED_RPM * (1 + 0.02 * rng.uniform(-1, 1, n_runs)), load_nm=LOAD_NM,
                  phase_rad=phases, fs_hz=fs_int, x0=x0s, substeps=substeps)
        simulate_train_batch(tm, n_steps=100, **kw)  # compile or load from the cache
        naive, fast = [], []
        for _ in range(PAIRS):
            c0 = time.process_time()
            simulate_train_reference(tm, speed_rpm=SPEED_RPM, load_nm=LOAD_NM, phase_rad=phase,
                                     n_samples=int(baseline_s * fs_int), fs_hz=fs_int, x0=x0, naive=True)
            naive.append((time.process_time() - c0) / baseline_s)
            c0 = time.process_time()
            simulate_train_batch(tm, n_steps=int(dur * fs_int), **kw)
            fast.append((time.process_time() - c0) / (n_runs * dur))
        ratios = np.asarray(naive) / np.asarray(fast)
        ratio = float(np.median(ratios))
        print(f"speed, two-stage train, {name}, {fs_int / 1e3:.1f} kHz x substeps={substeps}: "
              f"naive {np.median(naive):.1f} CPU s, fast path "
              f"{np.median(fast) * 1e3:.1f} CPU ms per simulated second (medians of {PAIRS} back-to-back pairs; "
              f"naive: BDF, default tolerances, {baseline_s * 1e3:.0f} ms, one signal; fast: {n_runs} runs x "
              f"{dur} s); speed-up {ratio:.0f}x CPU ({', '.join(f'{r:.0f}' for r in ratios)}) "
              f"(target >= 1000x: {'met' if ratio >= 1000 else 'NOT met'})", flush=True)


def one_stage() -> None:
    from gearnet.physics.contact.fast import simulate_contact_batch
    from gearnet.physics.contact.model import ContactModel, contact_tables
    from gearnet.physics.dynamics.model import GearboxModel
    from gearnet.physics.mesh.faults import make_fault
    from gearnet.physics.mesh.geometry import GearPair

    worst = 0.0
    for fault in ("healthy", "broken"):
        cm = ContactModel(GearboxModel(), contact_tables(make_fault(fault), GearPair(), ContactSettings()))
        tm = TrainModel.from_contact(cm)
        ecc = (7.5e-6, 0.4, 1.0e-5, 2.1)
        x0 = cm.static_state(6.0, 69.6, 17, ecc)[None]
        kw = dict(speed_rpm=SPEED_RPM, load_nm=69.6, phase_rad=[6.0], fs_hz=FS_INT, n_steps=int(0.05 * FS_INT), x0=x0)
        a = simulate_contact_batch(cm, ecc=[ecc], gear_offset=17, **kw).pinion_y[0]
        b = simulate_train_batch(tm, ecc=[[ecc]], gear_offset=[17], **kw).pinion_y[0]
        worst = max(worst, float(np.max(np.abs(a - b)) / np.max(np.abs(a))))
    print(f"one-stage train vs the single pair's fast path (healthy and broken, grade-6 runout, 50 ms, 69.6 N m): "
          f"largest difference {worst:.1e} of the largest displacement", flush=True)
    # the cost per mesh: the train's kernel on the pair against the pair's own, back to back
    cm = ContactModel(GearboxModel(), contact_tables(make_fault("healthy"), GearPair(), ContactSettings()))
    tm = TrainModel.from_contact(cm)
    rng = np.random.default_rng(0)
    phases = rng.uniform(0, 2 * np.pi, 16)
    x0 = np.stack([cm.static_state(p, 69.6) for p in phases])
    kw = dict(speed_rpm=SPEED_RPM, load_nm=69.6, phase_rad=phases, fs_hz=FS_INT, n_steps=int(0.3 * FS_INT), x0=x0)
    times = {"pair": [], "train": []}
    for _ in range(3):
        for name, run in (("pair", lambda: simulate_contact_batch(cm, **kw)),
                          ("train", lambda: simulate_train_batch(tm, **kw))):
            c0 = time.process_time()
            run()
            times[name].append((time.process_time() - c0) / (16 * 0.3) * 1e3)
    print(f"the single pair, 16 runs x 0.3 s, healthy, 69.6 N m: the pair's kernel {np.median(times['pair']):.1f}, "
          f"the train's {np.median(times['train']):.1f} CPU ms per simulated second (medians of 3 back-to-back)",
          flush=True)


def checks() -> None:
    """The figures the tests hold to bounds, printed: the energy balance over a missing tooth's
    impacts on stage 2, and the idler's FM4 with a broken tooth on stage 2's pinion."""
    from gearnet.features.shafts import compute_shaft_metrics, gear_train_shafts, shaft_metric_names
    from gearnet.physics.sensing.acquisition import StructuralPath
    from gearnet.physics.train.record import bearing_inputs, record_train

    tm = _train((StageSpec(19, 48, runout_gear_um=10.0), StageSpec(23, 41, fault="broken")))
    fs, n = 4 * FS_INT, int(0.03 * 4 * FS_INT)
    x = simulate_train_batch(tm, speed_rpm=SPEED_RPM, load_nm=LOAD_NM, phase_rad=[0.05], fs_hz=fs, n_steps=n,
                             states=True).states[0]
    terms = np.array([tm.energy_terms(i / fs, xi, 2 * np.pi * SPEED_RPM / 60, LOAD_NM, 0.05) for i, xi in enumerate(x)])
    p_net, p_diss = terms[:, 1] - terms[:, 2], terms[:, 2]
    work = np.concatenate([[0.0], np.cumsum(0.5 * (p_net[1:] + p_net[:-1]) / fs)])
    diss = float(np.sum(0.5 * (p_diss[1:] + p_diss[:-1]) / fs))
    resid = float(np.abs(terms[:, 0] - terms[0, 0] - work).max())
    print(f"energy balance, broken stage-2 pinion, 30 ms at {fs / 1e3:.1f} kHz: dissipated {diss * 1e3:.1f} mJ, "
          f"largest residual {resid / diss:.2%} of it", flush=True)
    fs_out, n_out = 25600.0, 2 * 25600
    shafts = gear_train_shafts([(19, 48), (23, 41)], ["input", "idler", "output"], SPEED_RPM / 60, fs_out)
    names = shaft_metric_names(shafts)
    rng = np.random.default_rng(0)
    part = rng.uniform(0.5, 1.0, (3, 1)) * np.ones((1, 4)) / 2.0  # tests/test_gear_train.py's _path(tm, [1, 1, 1, 1])
    for label, stage2 in (("healthy", StageSpec(23, 41)), ("broken stage-2 pinion", StageSpec(23, 41, fault="broken"))):
        tm = _train((STAGES[0], stage2))
        path = StructuralPath((2500.0, 4200.0, 6100.0), (0.03, 0.04, 0.05), part, ((1.0, -0.7, 0.5),), (25000.0,),
                              (0.05,), bearing_inputs(tm))
        rec = record_train(tm, path, speed_rpm=SPEED_RPM, load_nm=LOAD_NM, fs_hz=fs_out, n_samples=n_out,
                           pulses_per_rev=10)
        m = dict(zip(names, compute_shaft_metrics(rec.channels[None], fs_out, shafts, pulses=[rec.tacho_s],
                                                  pulses_per_rev=10)[0, 0], strict=True))
        print(f"gear metrics per shaft, {label} (2 s, 25.6 kHz, tachometer 10 ppr on the input): FM4 input "
              f"{m['input:fm4']:.2f}, idler {m['idler:fm4']:.2f}, output {m['output:fm4']:.2f}", flush=True)


def main() -> None:
    print(f"train bench: 19/48 + 23/41, {SPEED_RPM:g} rpm, {LOAD_NM:g} N m at the input", flush=True)
    tm = _train()
    modes = tm.natural_frequencies_hz()
    sub = tm.substeps_for(FS_INT)
    factor = tm.internal_factor_for(FS_OUT)
    print(f"highest natural frequency {modes[-1]:.0f} Hz (mean mesh stiffness): {FS_INT / modes[-1]:.1f} steps per "
          f"period at {FS_INT / 1e3:.1f} kHz, {FS_INT * sub / modes[-1]:.1f} at substeps={sub}, "
          f"{FS_OUT * factor / modes[-1]:.1f} at {FS_OUT * factor / 1e3:.1f} kHz ({FS_OUT / 1e3:.1f} kHz x {factor}, "
          f"the least multiple of the read-out's rate that holds the single pair's >= 10)", flush=True)
    settings = [(1, 4), (sub, 4)] + ([(1, factor)] if factor != 4 else [])
    statics()
    for subs, fac in settings:
        accuracy(substeps=subs, factor=fac)
    for subs, fac in settings:
        speed(substeps=subs, factor=fac)
    one_stage()
    checks()


if __name__ == "__main__":
    main()
