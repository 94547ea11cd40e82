"""Dynamics benchmark of the default one-way contact model (``physics.mesh=contact``).

In one run (``make bench BENCH=dynamics``):

1. accuracy: for every class of the default dataset, the generator's output (triangle-averaged
   ``y1''``, FIR-decimated to 25.6 kHz) from the compiled fast path against the same read-out of
   ``solve_ivp`` LSODA at rtol 1e-10 with max_step a quarter sample (the tight reference), 20 ms;
   on perfect gears, with grade-6 runout, and on a gear set of the default dataset (its ISO
   grade-6 pitch, profile and runout deviations, the gear tooth that meets tooth 0 given);
2. speed: the fast path (41 runs x 1.3 s of one class, as the generator batches them; without
   runout, as the baseline, with the default dataset's grade-6 runout, and on a grade-6 gear set
   with its deviations, each run its own gear tooth alignment) against the naive
   baseline, ``solve_ivp`` BDF at scipy's default tolerances, Python right-hand side,
   one signal, on the same nonlinear model (a short span, scaled to CPU seconds per simulated
   second), timed in ``PAIRS`` back-to-back pairs, the speed-up being the median of their ratios;
3. the paper-size dataset (6 classes x 533 segments x 0.1 s, the default ``data=simulated``)
   through ``generate`` with 2 processes;
3b. where the tasks run (docs/cluster.md): one dataset (6 x ``CLUSTER_SEGMENTS`` segments of the
   default settings) in one process, with ``data.n_jobs=2`` and on ``cluster.address=local:2``
   (two Dask workers), the three stores equal; and what moving a task's arrays back to the one
   writer costs beside computing them (pickle out and in, as Dask sends them);
4. opt-in (``GEARNET_BENCH_STREAM=1``): 100 000 segments streamed to disk, peak memory beside a
   10 000-segment run (flat memory: the two peaks are alike);
5. opt-in (``GEARNET_BENCH_ABLATION=1``): the fast path one run at a time and without the halving
   at contact changes (41 runs x 0.3 s each), the accuracy against the number of halvings and
   against the table size, and the compile time of a fresh install (empty numba cache).
"""

from __future__ import annotations

import os
import pathlib
import resource
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from gearnet.physics.contact.fast import simulate_contact_batch  # noqa: E402
from gearnet.physics.contact.model import simulate_contact_reference  # noqa: E402
from gearnet.physics.sensing.acquisition import (  # noqa: E402
    antialias_decimate,
    design_antialias_fir,
    triangle_average,
)

FS_INT = 102400.0
#: the pinion torque every run of this bench works at [N m]: the default dataset's data.load_nm
#: (half the design load), set by main()
LOAD_NM = 69.6
REPO = pathlib.Path(__file__).resolve().parents[1]


def _generator_config(overrides=()):
    from omegaconf import OmegaConf

    from gearnet.config import compose
    from gearnet.physics.dataset.generator import GeneratorConfig

    cfg = compose(list(overrides))
    return GeneratorConfig.from_config(OmegaConf.to_container(cfg.data, resolve=True),
                                       OmegaConf.to_container(cfg.physics, resolve=True), cfg.seed)


def _readout(y1: np.ndarray, taps: np.ndarray) -> np.ndarray:
    return antialias_decimate(triangle_average(y1, 1.0 / FS_INT), 4, taps)[..., 40:-40]


ECC = (7.5e-6, 0.4, 1.0e-5, 2.1)  # (e1 m, phi1, e2 m, phi2): ISO 1328 grade 6 runout, within U(0, F_r/2)


GEAR_OFFSET = 17  # the gear tooth that meets pinion tooth 0 at mesh 0 (deviations cases)


def unit_model(gen, label: int, unit: int = 0):
    """Class ``label`` on gear set ``unit`` of the default dataset: its contact model and the
    runout of the run whose gear tooth ``GEAR_OFFSET`` meets pinion tooth 0 (as build_plan)."""
    from gearnet.physics.contact.model import ContactModel, with_deviations

    cm = gen.contact_models()[label]
    dev = gen.unit_deviations(label, unit)
    ecc = (dev.pinion.runout_m, dev.pinion.runout_phase_rad, dev.gear.runout_m,
           float(np.mod(dev.gear.runout_phase_rad + 2 * np.pi * GEAR_OFFSET / dev.gear.teeth, 2 * np.pi)))
    return ContactModel(cm.model, with_deviations(cm.tables, dev), cm.drive), ecc


def accuracy(gen, span_s: float = 0.02, substeps: int | None = None,
             ecc=(0.0, 0.0, 0.0, 0.0), deviations: bool = False) -> float:
    taps = design_antialias_fir(4, triangle=True)
    substeps = gen.contact.contact_substeps if substeps is None else substeps
    what = (f"grade-{gen.iso_grade} deviations of each class's gear set 0, gear tooth {GEAR_OFFSET} at mesh 0"
            if deviations else f"perfect gears, eccentricity {ecc}")
    print(f"-- accuracy with physics.contact_substeps={substeps}, {what}")
    worst = 0.0
    for label, (name, cm) in enumerate(zip(gen.class_names, gen.contact_models(), strict=True)):
        offset = 0
        if deviations:
            cm, ecc = unit_model(gen, label)
            offset = GEAR_OFFSET
        n = int(span_s * FS_INT)
        phase = 6.0  # tooth 0 (the faulty one) meshes inside the window
        x0 = cm.static_state(phase, LOAD_NM, offset, ecc)
        fast = simulate_contact_batch(cm, speed_rpm=1200.0, load_nm=LOAD_NM, phase_rad=[phase],
                                      fs_hz=FS_INT, n_steps=n, x0=x0[None], gear_offset=offset,
                                      substeps=substeps, ecc=[ecc]).pinion_y[0]
        ref = simulate_contact_reference(cm, speed_rpm=1200.0, load_nm=LOAD_NM, phase_rad=phase,
                                         n_samples=n, fs_hz=FS_INT, method="LSODA", rtol=1e-10,
                                         x0=x0, ecc=ecc, gear_offset=offset)[:, 0]
        a, r = _readout(fast, taps), _readout(ref, taps)
        err = float(np.sqrt(np.mean((a - r) ** 2) / np.mean(r**2)))
        worst = max(worst, err)
        print(f"accuracy {name:8s}: relative RMS error {err:.2e} (25.6 kHz output, {span_s * 1e3:.0f} ms, "
              f"vs LSODA rtol 1e-10)", flush=True)
    print(f"accuracy, worst class: {worst:.2e} (target <= 1e-3: {'met' if worst <= 1e-3 else 'NOT met'})")
    return worst


#: measurement pairs per speed-up: each pair times the naive baseline and then the fast path back
#: to back, and the speed-up is the median of the pairs' ratios.  On this shared machine either
#: side moves by +-25 % from minute to minute (the other core's load); timing the two sides of a
#: ratio minutes apart, as this bench did before, let that drift decide the ratio (652-1705x over
#: four runs of one kernel), while a pair sees one load
PAIRS = 5


def _naive_once(cm, baseline_s: float, **kw) -> float:
    """CPU s per simulated second of one naive solve (solve_ivp BDF, Python RHS)."""
    c0 = time.process_time()
    simulate_contact_reference(cm, speed_rpm=1200.0, load_nm=LOAD_NM, fs_hz=FS_INT, naive=True, **kw)
    return (time.process_time() - c0) / baseline_s


def _fast_once(cm, n_runs: int, dur: float, kw: dict) -> float:
    """CPU s per simulated second of one fast-path call over ``n_runs`` runs of ``dur`` s."""
    c0 = time.process_time()
    simulate_contact_batch(cm, n_steps=int(dur * FS_INT), **kw)
    return (time.process_time() - c0) / (n_runs * dur)


def _paired(cm, naive_kw: dict, baseline_s: float, n_runs: int, dur: float, fast_kw: dict):
    """``PAIRS`` back-to-back (naive, fast) timings on one model: the medians of each side (CPU s
    per simulated second) and the median of the pairs' ratios (after a short call that compiles
    the fast path or loads it from the cache)."""
    simulate_contact_batch(cm, n_steps=100, **fast_kw)
    naive, fast = [], []
    for _ in range(PAIRS):
        naive.append(_naive_once(cm, baseline_s, **naive_kw))
        fast.append(_fast_once(cm, n_runs, dur, fast_kw))
    ratios = np.asarray(naive) / np.asarray(fast)
    return float(np.median(naive)), float(np.median(fast)), float(np.median(ratios)), ratios


def _speed_line(label: str, naive: float, fast: float, ratio: float, ratios, target: bool) -> None:
    verdict = (f"target >= 1000x: {'met' if ratio >= 1000 else 'NOT met'}" if target
               else "the accuracy setting, not the default")
    print(f"{label}: naive {naive:.1f} CPU s, fast path {fast * 1e3:.1f} CPU ms per simulated second "
          f"(medians of {PAIRS} back-to-back pairs); speed-up {ratio:.0f}x CPU, median of the pairs "
          f"({', '.join(f'{r:.0f}' for r in ratios)}) ({verdict})", flush=True)


def speed(gen, baseline_s: float = 0.004, substeps: int | None = None) -> None:
    """The fast path against the naive baseline on the same model, in back-to-back pairs."""
    cm = gen.contact_models()[1]  # broken: the hardest for the naive baseline too
    phase = 6.0
    x0 = cm.static_state(phase, LOAD_NM)
    n = int(baseline_s * FS_INT)
    n_runs, dur = 41, 1.3
    print(f"speed: naive = solve_ivp BDF, default tolerances, Python RHS, one signal, {baseline_s * 1e3:.0f} ms "
          f"span; fast path = {n_runs} runs x {dur} s of one class, as the generator batches them", flush=True)
    rng = np.random.default_rng(0)
    phases = rng.uniform(0, 2 * np.pi, n_runs)
    x0s = np.stack([cm.static_state(p, LOAD_NM) for p in phases])
    default = gen.contact.contact_substeps if substeps is None else substeps
    naive_kw = dict(phase_rad=phase, n_samples=n, x0=x0)
    for subs, ecc in ((default, None), (2, None), (default, ECC)):
        kw = dict(speed_rpm=1200.0 * (1 + 0.02 * rng.uniform(-1, 1, n_runs)), load_nm=LOAD_NM,
                  phase_rad=phases, fs_hz=FS_INT, x0=x0s, substeps=subs,
                  ecc=None if ecc is None else [ecc])
        what = "perfect gears, no runout" if ecc is None else f"grade-6 runout {ecc}, as the default dataset"
        _speed_line(f"fast path, contact_substeps={subs}, {what}",
                    *_paired(cm, naive_kw, baseline_s, n_runs, dur, kw), target=subs == default)
    if os.environ.get("GEARNET_BENCH_ABLATION") == "1":  # what the lanes and the halving give
        for label, extra in (("one run at a time (lanes=1)", {"lanes": 1}),
                             ("no halving at contact changes (event_depth=0)", {"event_depth": 0}),
                             ("both", {"lanes": 1, "event_depth": 0})):
            kw = dict(speed_rpm=1200.0, load_nm=LOAD_NM, phase_rad=phases, fs_hz=FS_INT, x0=x0s,
                      n_steps=int(0.3 * FS_INT), **extra)
            c0 = time.process_time()
            simulate_contact_batch(cm, **kw)
            cpu = (time.process_time() - c0) / (n_runs * 0.3)
            print(f"ablation, {label}: {cpu * 1e3:.1f} CPU ms per simulated second", flush=True)
    # a grade-6 gear set of the default dataset: the naive baseline on the same model, and the
    # fast path over 41 runs of that set, each its own gear tooth alignment and the set's runout
    cm, ecc = unit_model(gen, 1)
    x0 = cm.static_state(phase, LOAD_NM, GEAR_OFFSET, ecc)
    offsets = rng.integers(0, 48, n_runs)
    eccs = [(ecc[0], ecc[1], ecc[2], float(np.mod(ecc[3] + 2 * np.pi * (g - GEAR_OFFSET) / 48, 2 * np.pi)))
            for g in offsets]
    x0s = np.stack([cm.static_state(p, LOAD_NM, int(g), e) for p, g, e in zip(phases, offsets, eccs, strict=True)])
    kw = dict(speed_rpm=1200.0 * (1 + 0.02 * rng.uniform(-1, 1, n_runs)), load_nm=LOAD_NM,
              phase_rad=phases, fs_hz=FS_INT, x0=x0s, substeps=default, ecc=eccs, gear_offset=offsets)
    _speed_line(f"fast path, contact_substeps={default}, grade-{gen.iso_grade} gear set with its deviations "
                f"(broken, set 0; naive on the same gears)",
                *_paired(cm, dict(phase_rad=phase, n_samples=n, x0=x0, ecc=ecc, gear_offset=GEAR_OFFSET),
                         baseline_s, n_runs, dur, kw), target=True)


def paper_size(gen_overrides=("data.n_jobs=2",)) -> None:
    from gearnet.physics.dataset.generator import generate

    gen = _generator_config(gen_overrides)
    with tempfile.TemporaryDirectory() as d:
        out = pathlib.Path(d) / "paper.h5"
        w0 = time.perf_counter()
        generate(gen, out, progress=False)
        wall = time.perf_counter() - w0
        size = out.stat().st_size
    n_seg = len(gen.class_names) * gen.segments_per_class
    print(f"paper-size default dataset ({n_seg} segments x {gen.segment_s} s, n_jobs=2): {wall:.1f} s "
          f"wall, {n_seg / wall:.0f} segments/s, {size / 1e6:.0f} MB (target <= 60 s: "
          f"{'met' if wall <= 60 else 'NOT met'})")


#: segments per class of the cluster line (1800 segments, about 22 MB)
CLUSTER_SEGMENTS = 300


def cluster_line(per_class: int = CLUSTER_SEGMENTS) -> None:
    import hashlib
    import pickle

    from gearnet.physics.dataset.generator import build_plan, generate, simulate_runs
    from gearnet.physics.dataset.plan import _tasks
    from gearnet.utils.cluster import ClusterSettings, task_executor

    def digest(path):
        import h5py

        with h5py.File(path, "r") as f:
            return f.attrs["content_sha256"], hashlib.sha256(f["signals"][()].tobytes()).hexdigest()

    walls, digests = {}, {}
    with tempfile.TemporaryDirectory() as d:
        for name, jobs, cluster in (("one process", 1, None), ("n_jobs=2", 2, None),
                                    ("local:2", 1, ClusterSettings("local:2"))):
            gen = _generator_config([f"data.segments_per_class={per_class}", f"data.n_jobs={jobs}"])
            out = pathlib.Path(d) / f"{jobs}-{cluster is not None}.h5"
            w0 = time.perf_counter()
            generate(gen, out, progress=False, cluster=cluster)  # local:2: its start and stop counted
            walls[name] = time.perf_counter() - w0
            digests[name] = digest(out)
            size = out.stat().st_size
    same = len(set(digests.values())) == 1
    n = 6 * per_class
    w0 = time.perf_counter()
    with task_executor(ClusterSettings("local:2"), announce=lambda line: None):
        pass
    start = time.perf_counter() - w0
    print(f"one dataset ({n} segments, {size / 1e6:.1f} MB) in one process {walls['one process']:.1f} s, "
          f"n_jobs=2 {walls['n_jobs=2']:.1f} s, cluster local:2 {walls['local:2']:.1f} s "
          f"({walls['one process'] / walls['local:2']:.2f}x one process, {walls['n_jobs=2'] / walls['local:2']:.2f}x "
          f"n_jobs=2; {start:.1f} s of it starting and stopping the 2 workers); stores "
          f"{'identical (content hash and signals)' if same else 'DIFFERENT'}", flush=True)
    gen = _generator_config([f"data.segments_per_class={per_class}", "data.n_jobs=1"])
    task = _tasks(gen, build_plan(gen))[0]
    c0 = time.perf_counter()
    records = simulate_runs(gen, task, None, True)
    compute = time.perf_counter() - c0
    c0 = time.perf_counter()
    blob = pickle.dumps(records, protocol=5)
    pickle.loads(blob)
    move = time.perf_counter() - c0
    n_seg = sum(r.n_segments for r in task)
    print(f"one task ({len(task)} runs, {n_seg} segments): computed in {compute:.2f} s, its result "
          f"({len(blob) / 1e6:.2f} MB) pickled out and in in {move * 1e3:.1f} ms ({move / compute:.2%} of the "
          f"compute): returning arrays to the one writer costs little beside making them", flush=True)
    writer_rate()
    cluster_memory()


def cluster_memory(sizes=(CLUSTER_SEGMENTS, 2 * CLUSTER_SEGMENTS)) -> dict[int, float]:
    """Peak resident memory of each ``local:2`` worker process while a dataset is generated, for
    two dataset sizes: flat when it does not grow with the dataset (the bounded task window)."""
    import threading

    import psutil

    from gearnet.physics.dataset.generator import generate
    from gearnet.utils.cluster import ClusterSettings

    peaks = {}
    with tempfile.TemporaryDirectory() as d:
        for per_class in sizes:
            gen = _generator_config([f"data.segments_per_class={per_class}", "data.n_jobs=1"])
            seen: dict[int, float] = {}
            stop = threading.Event()

            def sample(seen=seen, stop=stop):
                while not stop.is_set():
                    for c in psutil.Process().children(recursive=True):
                        try:
                            if "worker" in " ".join(c.cmdline()) or c.name().startswith("python"):
                                seen[c.pid] = max(seen.get(c.pid, 0.0), c.memory_info().rss / 2**20)
                        except psutil.Error:
                            pass
                    stop.wait(0.2)

            t = threading.Thread(target=sample, daemon=True)
            t.start()
            generate(gen, pathlib.Path(d) / f"m{per_class}.h5", progress=False, cluster=ClusterSettings("local:2"))
            stop.set()
            t.join()
            peaks[per_class] = max(seen.values()) if seen else float("nan")
    print("cluster local:2, peak resident memory of the largest worker process: " + ", ".join(
        f"{6 * n} segments {peaks[n]:.0f} MiB" for n in sizes), flush=True)
    return peaks


def writer_rate(n_segments: int = 4000, samples: int = 2560) -> float:
    """The one writer's own rate: segments appended (hashes, Fletcher-32, the commit) [MB/s]."""
    from gearnet.store import SignalStoreWriter

    x = np.random.default_rng(0).standard_normal((40, 1, samples)).astype(np.float32)
    with tempfile.TemporaryDirectory() as d:
        w0 = time.perf_counter()
        with SignalStoreWriter(pathlib.Path(d) / "w.h5", fs_hz=25600.0, class_names=["a"], channel_names=["y1"],
                               segment_samples=samples, ragged_fields=("tacho_s",)) as w:
            for i in range(n_segments // 40):
                w.append(x, label=0, fault="a", run_id=i, speed_rpm=1200.0, load_nm=11.0,
                         tacho_s=[np.arange(3.0)] * 40)
        wall = time.perf_counter() - w0
    mb = n_segments * samples * 4 / 1e6
    print(f"the one writer: {n_segments} segments ({mb:.0f} MB) in {wall:.2f} s, {mb / wall:.0f} MB/s, "
          f"{n_segments / wall:.0f} segments/s (hashes and checksums included)", flush=True)
    return mb / wall


def stream(n_segments: int) -> tuple[float, float]:
    """Generate ``n_segments`` with ``gearnet simulate`` in a child process; wall s, peak MiB."""
    per_class = -(-n_segments // 6)
    with tempfile.TemporaryDirectory() as d:
        out = pathlib.Path(d) / "big.h5"
        code = ("import resource, sys; from gearnet.cli import main; "
                "rc = main(sys.argv[1:]); "
                "print('PEAK', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "
                "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); sys.exit(rc)")
        w0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-c", code, "simulate", "--out", str(out),
                              f"data.segments_per_class={per_class}", "data.n_jobs=2"],
                             capture_output=True, text=True, cwd=REPO,
                             env={**os.environ, "PYTHONPATH": str(REPO)})
        wall = time.perf_counter() - w0
        if res.returncode != 0:
            raise RuntimeError(res.stderr[-2000:])
        peak = [line for line in res.stdout.splitlines() if line.startswith("PEAK")][-1].split()
        size = out.stat().st_size
    print(f"streamed {6 * per_class} segments: {wall:.1f} s wall, {size / 1e9:.2f} GB, peak RSS "
          f"main {int(peak[1]) / 1024:.0f} MiB, largest worker {int(peak[2]) / 1024:.0f} MiB", flush=True)
    return wall, max(int(peak[1]), int(peak[2])) / 1024


def ablation_accuracy_and_compile(gen) -> None:
    """What the halving and the table size do to the accuracy, and the first-call compile time."""
    from gearnet.physics.contact.model import ContactModel, ContactSettings, contact_tables
    from gearnet.physics.dynamics.model import GearboxModel
    from gearnet.physics.mesh.faults import make_fault
    from gearnet.physics.mesh.geometry import GearPair

    taps = design_antialias_fir(4, triangle=True)
    phase = 6.0

    def error(cm, n, ecc=(0.0, 0.0, 0.0, 0.0), **kw):
        x0 = cm.static_state(phase, LOAD_NM)
        ref = simulate_contact_reference(cm, speed_rpm=1200.0, load_nm=LOAD_NM, phase_rad=phase,
                                         n_samples=n, fs_hz=FS_INT, method="LSODA", rtol=1e-10,
                                         x0=x0, ecc=ecc)[:, 0]
        out = []
        for extra in kw.pop("variants"):
            y = simulate_contact_batch(cm, speed_rpm=1200.0, load_nm=LOAD_NM, phase_rad=[phase],
                                       fs_hz=FS_INT, n_steps=n, x0=x0[None], ecc=[ecc],
                                       **extra).pinion_y[0]
            a, r = _readout(y, taps), _readout(ref, taps)
            out.append(float(np.sqrt(np.mean((a - r) ** 2) / np.mean(r**2))))
        return out

    depths = (0, 2, 4, 8)
    errs = error(gen.contact_models()[1], int(0.01 * FS_INT), ECC,
                 variants=[{"event_depth": d} for d in depths])
    print("ablation, broken with grade-6 runout, 10 ms: relative RMS error at "
          + ", ".join(f"{d} halvings {e:.1e}" for d, e in zip(depths, errs, strict=True)), flush=True)
    for points in (1024, 4096, 16384):
        cm = ContactModel(GearboxModel(), contact_tables(make_fault("healthy"), GearPair(),
                                                         ContactSettings(table_points=points)))
        e1, e2 = error(cm, int(0.02 * FS_INT), variants=[{"substeps": 1}, {"substeps": 2}])
        print(f"ablation, healthy, 20 ms, {points}-point tables (reference on the same tables): "
              f"{e1:.2e} / {e2:.2e} at 1 / 2 steps per sample", flush=True)
    code = ("import resource; from gearnet.physics.contact.model import ContactModel, ContactSettings, "
            "contact_tables; from gearnet.physics.contact.fast import simulate_contact_batch; "
            "from gearnet.physics.dynamics.model import GearboxModel; from gearnet.physics.mesh.faults import "
            "make_fault; from gearnet.physics.mesh.geometry import GearPair; "
            "cm = ContactModel(GearboxModel(), contact_tables(make_fault('healthy'), GearPair(), "
            "ContactSettings())); r0 = resource.getrusage(resource.RUSAGE_SELF).ru_utime; "
            "simulate_contact_batch(cm, speed_rpm=1200.0, load_nm=11.0, phase_rad=[1.0], "
            "fs_hz=102400.0, n_steps=10); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_utime - r0)")
    with tempfile.TemporaryDirectory() as d:
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO),
                                            "NUMBA_CACHE_DIR": d})
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-2000:])
    print(f"first call with an empty numba cache (a fresh install): "
          f"{float(res.stdout.split()[-1]):.1f} CPU s to compile", flush=True)


def main() -> None:
    global LOAD_NM
    gen = _generator_config()
    LOAD_NM = float(gen.load_nm)
    print(f"dynamics bench at the default operating point: 1200 rpm, {LOAD_NM:g} N m (data.load_nm)", flush=True)
    accuracy(gen)
    accuracy(gen, ecc=ECC)  # the default dataset has runout: the hardest case found for events
    accuracy(gen, deviations=True)  # the default dataset's gear sets: pitch, profile and runout
    accuracy(gen, substeps=2)  # the accuracy setting: twice the cost of the default
    speed(gen)
    if os.environ.get("GEARNET_BENCH_ABLATION") == "1":
        ablation_accuracy_and_compile(gen)
    paper_size()
    cluster_line()
    if os.environ.get("GEARNET_BENCH_STREAM") == "1":
        _, small = stream(10_000)
        _, big = stream(100_000)
        print(f"memory 100 000 vs 10 000 segments: {big:.0f} vs {small:.0f} MiB peak "
              f"({'flat' if big <= 1.2 * small else 'NOT flat'})")
    else:
        print("100 000-segment streaming run: opt-in, GEARNET_BENCH_STREAM=1 make bench BENCH=dynamics")
    print(f"peak RSS of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
