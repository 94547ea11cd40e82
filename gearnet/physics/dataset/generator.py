"""The physics dataset generator: classes x runs x segments, streamed into a signal store.

A dataset is a list of runs (:func:`build_plan`).  Each run is one realisation of one class: its
own initial pinion angle, speed/load jitter, noise seed and gear tooth at mesh 0, all drawn from
``seed`` through ``numpy.random.SeedSequence`` (one child per class, one grandchild per run), so
the same seed gives bit-identical signals whatever ``n_jobs`` is.  A class holds
``data.units_per_class`` physical gear sets (units), each with its own ISO 1328 manufacturing
deviations at ``data.iso_grade`` (:mod:`gearnet.physics.mesh.deviations`, drawn from
``SeedSequence(seed, spawn_key=(UNIT_KEY, class, unit))``, independent of the run count); the
class's runs are shared out among its units in consecutive blocks.  A run is simulated from its static
equilibrium, its start-up transient (``settle_time_constants`` x the slowest decay time of the
linearised model) is discarded, and the rest is cut into contiguous, non-overlapping segments.

Runs that share class and speed share the step matrices of :class:`FastSolver` (its periodic
one-revolution-map path, or lock-step stepping where the speed gives no whole number of internal
steps per revolution); tasks of at most ``batch_runs`` runs are fixed by the plan, so results do
not depend on ``n_jobs``.  The recorded signal is the triangle-weighted mean of ``y1''`` around each
internal sample (:func:`~gearnet.physics.sensing.acquisition.triangle_average`, anti-aliased), low-passed and
decimated to ``fs_hz``.  Tasks run in
``n_jobs`` processes, or on a Dask cluster (``cluster.address``, :mod:`gearnet.utils.cluster`),
and their segments are written to the store in plan order as they arrive, so memory does not grow
with the dataset and the store is the same wherever the tasks ran.  See ``docs/physics.md``.
"""

from __future__ import annotations

import json
import logging
import math
import os
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gearnet.utils.cluster import ClusterSettings, show_line, task_executor
from gearnet.utils.pulses import window_pulses

from ..dynamics.model import GearboxModel, quantize_phase
from ..sensing.acquisition import (
    add_measurement_noise,
    design_antialias_fir,
    record_acceleration,
    tachometer_pulses,
)
from ..sensing.sensors import (
    BEARING_DOFS,
    SensorLevels,
    bearing_forces,
    reference_levels,
    sensor_signals,
)

# the plan (runs, their units, tasks) lives in plan.py, the settings in settings.py; both
# re-exported here, where they always were
from .context import run_timing, simulation_context
from .plan import RunSpec, UnitModels, _tasks, build_plan, snap_speed_rpm  # noqa: F401
from .settings import CHANNEL_NAMES, SAMPLES_PER_MODE, UNIT_KEY, GeneratorConfig  # noqa: F401

__all__ = ["GeneratorConfig", "RunSpec", "RunRecord", "build_plan", "generate", "generate_from_settings",
           "settings_yaml", "simulate_runs", "snap_speed_rpm", "CHANNEL_NAMES", "UNIT_KEY"]

log = logging.getLogger("gearnet.physics")



@dataclass
class RunRecord:
    """One simulated run as the store keeps it: ``signals [n_seg, 1, samples]`` (float32),
    ``speed_rpm [n_seg]`` (the realised mean pinion speed over each segment, from the simulated
    angle) and, per segment, the tachometer pulse times (s from the segment's first sample; the
    pulses inside it and the nearest one on either side) of the pinion (``tacho_s``) and of the
    gear (``tacho_gear_s``), one mark per revolution at the shaft's angle 0 (the gear's: its
    tooth 0, which meets pinion tooth 0 at mesh ``-gear_offset``)."""

    signals: np.ndarray
    speed_rpm: np.ndarray
    tacho_s: list
    tacho_gear_s: list


def simulate_runs(cfg: GeneratorConfig, runs: list[RunSpec],
                  noise_rms_m_per_s2: float | None = None, records: bool = False) -> list:
    """Segments of runs (any classes and units; the linear mesh: one speed per class): one
    float32 array [n_seg, channels, samples] each (one channel without ``data.sensors``), or
    with ``records=True`` one :class:`RunRecord` each, in the order of ``runs``.
    ``noise_rms_m_per_s2``: white measurement noise of this absolute level (the dataset's, see
    :func:`noise_level`); ``None``: ``data.noise_rms_m_per_s2``, or, for the linear mesh with
    ``data.noise_snr_db``, the old per-run SNR (only where neither is known).  With
    ``data.sensors`` it is the dataset's :class:`SensorLevels` (:func:`sensor_levels`; None: the
    gear signal alone, no background and no noise)."""
    groups: dict = {}
    for i, r in enumerate(runs):
        groups.setdefault((r.label, r.unit), []).append(i)
    if len(groups) > 1:
        out: list = [None] * len(runs)
        for idx in groups.values():
            for i, res in zip(idx, _simulate_group(cfg, [runs[i] for i in idx], noise_rms_m_per_s2,
                                                   records), strict=True):
                out[i] = res
        return out
    return _simulate_group(cfg, runs, noise_rms_m_per_s2, records)


def _simulate_group(cfg: GeneratorConfig, runs: list[RunSpec],
                    noise_rms_m_per_s2: float | None = None, records: bool = False) -> list:
    """:func:`simulate_runs` for runs of one class and unit (and, for the linear mesh, one
    speed); with ``data.sensors``, :func:`_simulate_sensor_runs`."""
    if cfg.sensors is not None:
        return _simulate_sensor_runs(cfg, runs, noise_rms_m_per_s2, records)
    tables, solver, settle_s, taps = simulation_context(cfg)
    q = cfg.oversample
    seg = cfg.segment_samples
    n_settle, pad = run_timing(cfg)
    n_seg = max(r.n_segments for r in runs)
    n_rec = n_seg * seg * q
    n_steps = n_settle + n_rec + pad
    subs = cfg.substeps
    fs_int = cfg.fs_internal_hz
    t_out = None  # contact mesh: (u1, u2) at the output-rate grid from step a_first
    # y1 one internal sample beyond each end: the output is the triangle-weighted mean of y1''
    # around each internal sample (anti-aliased, docs/physics.md), from y1 itself
    if cfg.contact.mesh == "linear":
        out = solver.simulate(tables[runs[0].label], speed_rpm=runs[0].speed_rpm,
                              load_nm=[r.load_nm for r in runs],
                              phase_rad=[r.phase_rad for r in runs],
                              n_steps=(n_steps + 1) * subs, record_from=(n_settle - pad - 1) * subs,
                              outputs=("pinion_y",))
        y1 = out.pinion_y[:, ::subs]
    else:
        from ..contact.fast import simulate_contact_batch

        # one revolution beyond the last segment, so that its tachometer pulse after the end exists
        rev = int(math.ceil(1.05 * fs_int * 60.0 / min(r.speed_rpm for r in runs)))
        n_total = n_settle + n_rec + max(pad, rev) + 1
        a_first = n_settle % q
        out = simulate_contact_batch(solver(runs[0].label, runs[0].unit),
                                     speed_rpm=[r.speed_rpm for r in runs],
                                     load_nm=[r.load_nm for r in runs],
                                     phase_rad=[r.phase_rad for r in runs],
                                     fs_hz=fs_int, n_steps=n_total,
                                     record_from=n_settle - pad - 1,
                                     substeps=cfg.contact.contact_substeps,
                                     ecc=[r.ecc for r in runs],
                                     angles=(a_first, q, (n_total - 1 - a_first) // q + 1),
                                     gear_offset=[r.gear_offset for r in runs])
        y1 = out.pinion_y[:, : n_rec + 2 * pad + 2]
        t_out = (a_first, out.angles)
    dec = record_acceleration(y1, fs_int, q, taps, pad // q, n_seg * seg)
    if noise_rms_m_per_s2 is None:
        noise_rms_m_per_s2 = cfg.noise_rms_m_per_s2
    result = []
    for i, run in enumerate(runs):
        sig = dec[i, : run.n_segments * seg].copy()
        sigma = noise_rms_m_per_s2
        if sigma is None and cfg.noise_snr_db is not None:  # no dataset level given: per run
            sigma = math.sqrt(float(np.mean(sig**2)) / 10.0 ** (cfg.noise_snr_db / 10.0))
        sig = add_measurement_noise(sig, sigma, run.noise_seed)
        sig = sig.reshape(run.n_segments, 1, seg).astype(np.float32)
        result.append(_record(cfg, run, sig, n_settle, t_out, i) if records else sig)
    return result


#: runs simulated together when the housing path needs their states at every internal sample
#: (bounds the memory of a task: 16 runs x 1.5 s x 103 kHz x 4 states = 80 MB)
SENSOR_CHUNK_RUNS = 16


def _simulate_sensor_runs(cfg: GeneratorConfig, runs: list[RunSpec], levels: SensorLevels | None,
                          records: bool) -> list:
    """:func:`simulate_runs` with ``data.sensors``: the pinion channel (if kept) as without
    sensors, and every housing channel from the bearings' forces on the housing through the
    installation's path (remounted per run), the background and the measurement noise per
    channel (``levels``; None: none of them).  Every run is simulated from its static start, so
    the path settles with the mechanics (:meth:`GeneratorConfig.settle_s`)."""
    tables, solver, _, taps = simulation_context(cfg)
    st = cfg.sensors
    path = cfg.installation()
    taps_plain = _plain_taps(cfg.oversample)
    q, seg, fs_int = cfg.oversample, cfg.segment_samples, cfg.fs_internal_hz
    n_settle, pad = run_timing(cfg)
    n_seg = max(r.n_segments for r in runs)
    n_out = n_seg * seg
    n_rec = n_out * q
    p = cfg.physics
    result = []
    for c0 in range(0, len(runs), SENSOR_CHUNK_RUNS):
        chunk = runs[c0:c0 + SENSOR_CHUNK_RUNS]
        t_out = None
        if cfg.contact.mesh == "linear":
            n_steps = n_settle + n_rec + pad + 1
            sim = solver.simulate(tables[chunk[0].label], speed_rpm=chunk[0].speed_rpm,
                                  load_nm=[r.load_nm for r in chunk],
                                  phase_rad=[r.phase_rad for r in chunk],
                                  n_steps=n_steps * cfg.substeps, record_from=0,
                                  outputs=("pinion_y", "bearing_states"))
            y1_all = sim.pinion_y[:, ::cfg.substeps]
            dofs = sim.bearing_states[:, ::cfg.substeps]
        else:
            from ..contact.fast import simulate_contact_batch

            rev = int(math.ceil(1.05 * fs_int * 60.0 / min(r.speed_rpm for r in chunk)))
            n_total = n_settle + n_rec + max(pad, rev) + 1
            sim = simulate_contact_batch(solver(chunk[0].label, chunk[0].unit),
                                         speed_rpm=[r.speed_rpm for r in chunk],
                                         load_nm=[r.load_nm for r in chunk],
                                         phase_rad=[r.phase_rad for r in chunk],
                                         fs_hz=fs_int, n_steps=n_total, record_from=0,
                                         substeps=cfg.contact.contact_substeps,
                                         ecc=[r.ecc for r in chunk],
                                         angles=(0, q, (n_total - 1) // q + 1), dofs=BEARING_DOFS,
                                         gear_offset=[r.gear_offset for r in chunk])
            y1_all, dofs = sim.pinion_y, sim.dofs
            t_out = (0, sim.angles)
        y1 = y1_all[:, n_settle - pad - 1: n_settle + n_rec + pad + 1]
        pinion = record_acceleration(y1, fs_int, q, taps, pad // q, n_out)
        forces = bearing_forces(dofs, p.bearing_stiffness_n_per_m, p.bearing_damping_n_s_per_m)
        for i, run in enumerate(chunk):
            rng = np.random.default_rng(np.random.SeedSequence([run.noise_seed, 0x5E4503]))
            theta = _shaft_angles(cfg, run, t_out, i, n_settle, n_out)
            housing = sensor_signals(st, levels, path, forces[i], fs_int, q, taps_plain, n_settle,
                                     n_out, theta, rng, background=levels is not None)
            sig = np.concatenate([pinion[i:i + 1], housing]) if st.keep_pinion else housing
            sig = sig[:, : run.n_segments * seg]
            if levels is not None and any(levels.noise_rms):
                noise = np.random.default_rng(run.noise_seed).standard_normal(sig.shape)
                sig = sig + noise * np.asarray(levels.noise_rms)[:, None]
            sig = sig.reshape(sig.shape[0], run.n_segments, seg).transpose(1, 0, 2)
            sig = np.ascontiguousarray(sig, dtype=np.float32)
            result.append(_record(cfg, run, sig, n_settle, t_out, i) if records else sig)
    return result


def _plain_taps(factor: int) -> np.ndarray:
    return design_antialias_fir(factor)


def _shaft_angles(cfg: GeneratorConfig, run: RunSpec, t_out, i: int, n_settle: int,
                  n_out: int) -> dict[str, np.ndarray]:
    """Pinion and gear angles (rad) at the run's output samples ``j`` (internal step
    ``n_settle + q j``): the simulated ones (contact mesh), or the nominal rotation."""
    q, fs_int = cfg.oversample, cfg.fs_internal_hz
    omega = 2.0 * math.pi * run.speed_rpm / 60.0
    ratio = cfg.model().ratio
    t = (n_settle + q * np.arange(n_out)) / fs_int
    if t_out is None:  # the linear mesh's own (nominal) angle, as FastSolver runs it
        nominal = float(quantize_phase(run.phase_rad, run.speed_rpm, fs_int * cfg.substeps)) + omega * t
        return {"pinion": nominal, "gear": ratio * nominal}
    nominal = run.phase_rad + omega * t
    u = t_out[1][i, n_settle // q: n_settle // q + n_out]
    return {"pinion": nominal + u[:, 0], "gear": ratio * nominal + u[:, 1]}


def _record(cfg: GeneratorConfig, run: RunSpec, sig: np.ndarray, n_settle: int, t_out, i: int) -> RunRecord:
    """The run's realised segment speeds and tachometer pulses (module docstring of RunRecord).

    Contact mesh: from the simulated ``u1, u2`` at the output-rate grid.  Linear mesh: its own
    angle is the nominal one (it looks k_t up there, and it conserves the rigid-body momentum
    exactly), ``quantize_phase(phase) + Omega t`` as :class:`FastSolver` runs it."""
    fs_int, q = cfg.fs_internal_hz, cfg.oversample
    seg = cfg.segment_samples
    omega = 2.0 * math.pi * run.speed_rpm / 60.0
    ratio = GearboxModel(cfg.physics, cfg.pair()).ratio
    starts = (n_settle + q * seg * np.arange(run.n_segments)) / fs_int  # s from the simulation start
    dur = seg / cfg.fs_hz
    if t_out is None:
        phase = float(quantize_phase(run.phase_rad, run.speed_rpm, fs_int * cfg.substeps))
        t_end = starts[-1] + dur + 1.05 * 60.0 / run.speed_rpm  # one pulse beyond the last segment
        t = np.arange(0, int(math.ceil(t_end * fs_int)), q) / fs_int
        th1 = phase + omega * t
        th2 = ratio * th1
        speed = np.full(run.n_segments, float(run.speed_rpm))
    else:
        a_first, angles = t_out
        t = (a_first + q * np.arange(angles.shape[1])) / fs_int
        th1 = run.phase_rad + omega * t + angles[i, :, 0]
        th2 = ratio * (run.phase_rad + omega * t) + angles[i, :, 1]
        j0 = (n_settle - a_first) // q + seg * np.arange(run.n_segments)
        speed = (th1[j0 + seg] - th1[j0]) / dur * 60.0 / (2.0 * math.pi)
    dt = q / fs_int
    th2 = th2 + 2.0 * math.pi * run.gear_offset / cfg.pair().teeth_gear  # the gear's tooth 0
    pin = window_pulses(tachometer_pulses(th1, t[0], dt), starts, dur)
    gear = window_pulses(tachometer_pulses(th2, t[0], dt), starts, dur)
    return RunRecord(sig, speed, pin, gear)


def _worker_init() -> None:
    from gearnet.utils.interrupts import quiet_worker

    quiet_worker()
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:  # pragma: no cover
        pass


def _worker(args):
    cfg, runs, noise = args
    return simulate_runs(cfg, runs, noise, True)


def noise_level(cfg: GeneratorConfig, plan: list[RunSpec]) -> tuple[float | None, float | None]:
    """The dataset's absolute noise level ``(noise rms m/s^2, healthy reference rms m/s^2)``.

    ``data.noise_rms_m_per_s2`` if given; else, with ``data.noise_snr_db``, the RMS of the
    first ``data.noise_reference_runs`` healthy runs of the plan (simulated noise-free) over
    ``10^(snr/20)``; the same level for every class.  ``(None, None)`` without noise.
    With ``data.sensors`` see :func:`sensor_levels` (per channel)."""
    if cfg.noise_rms_m_per_s2 is not None:
        return cfg.noise_rms_m_per_s2, None
    if cfg.noise_snr_db is None:
        return None, None
    label = cfg.class_names.index("healthy")
    healthy = [r for r in plan if r.label == label]
    # the first runs of every unit in turn: the level does not hang on one gear set
    order = sorted(range(len(healthy)), key=lambda i: (sum(r.unit == healthy[i].unit
                                                           for r in healthy[:i]), healthy[i].unit))
    ref = [healthy[i] for i in order][: cfg.noise_reference_runs]
    sigs = simulate_runs(cfg, ref, 0.0)
    rms = math.sqrt(float(np.mean(np.concatenate([s.ravel() for s in sigs]).astype(float) ** 2)))
    return rms / 10.0 ** (cfg.noise_snr_db / 20.0), rms


#: store bytes per segment beyond its float32 samples (metadata columns, chunk indices)
_META_BYTES_PER_SEGMENT = 160


def check_store_size(cfg: GeneratorConfig, out_path: str | os.PathLike) -> None:
    """Refuse a dataset whose store would not fit the free space at ``out_path`` (one line)."""
    from gearnet.utils.atomic import check_free_space

    n = cfg.segments_per_class * len(cfg.class_names)
    per = len(CHANNEL_NAMES) * cfg.segment_samples * 4
    check_free_space(out_path, n * (per + _META_BYTES_PER_SEGMENT), what="signal store",
                     detail=f"data.segments_per_class={cfg.segments_per_class} x {len(cfg.class_names)} classes "
                            f"x {cfg.segment_samples} samples x 4 bytes")


def sensor_levels(cfg: GeneratorConfig, plan: list[RunSpec]) -> tuple[SensorLevels, np.ndarray | None]:
    """``data.sensors``' absolute levels and the healthy reference RMS per channel (m/s^2,
    before ``data.sensors.gain``; None where no reference was needed).

    The reference is the gear signal alone (no background, no noise) of the first
    ``data.noise_reference_runs`` healthy runs; relative background levels multiply it at each
    sensor, and ``data.noise_snr_db`` sets each channel's noise from it (the pinion channel's as
    without sensors).  ``data.noise_rms_m_per_s2`` is one level for every channel."""
    st = cfg.sensors
    n_ch = len(st.channel_names)
    needs_ref = (cfg.noise_snr_db is not None and cfg.noise_rms_m_per_s2 is None) or (
        st.relative and (st.background.lines or st.background.broadband_rms))
    ref = None
    if needs_ref:
        label = cfg.class_names.index("healthy")
        runs = [r for r in plan if r.label == label][: cfg.noise_reference_runs]
        sigs = simulate_runs(cfg, runs, None)
        x = np.concatenate([s.transpose(1, 0, 2).reshape(n_ch, -1) for s in sigs], axis=1)
        gain = np.concatenate([[1.0] if st.keep_pinion else [], np.asarray(st.gain)])
        ref = np.sqrt(np.mean(x.astype(float) ** 2, axis=1)) / gain
    if cfg.noise_rms_m_per_s2 is not None:
        noise = (cfg.noise_rms_m_per_s2,) * n_ch
    elif cfg.noise_snr_db is not None:
        noise = tuple(float(v) for v in ref / 10.0 ** (cfg.noise_snr_db / 20.0))
    else:
        noise = (0.0,) * n_ch
    housing_ref = None if ref is None else ref[1:] if st.keep_pinion else ref
    bb, lines = reference_levels(st, housing_ref if housing_ref is not None else np.ones(len(st.names)))
    # the noise applies to the recorded signal, which carries the sensors' gain
    gain_all = np.concatenate([[1.0] if st.keep_pinion else [], np.asarray(st.gain)])
    return SensorLevels(tuple(float(v) for v in np.asarray(noise) * gain_all), bb, lines), ref


def generate_from_settings(data: Mapping[str, Any], physics: Mapping[str, Any], seed: Any,
                           out_path: str | os.PathLike, *, overwrite: bool = False,
                           progress: bool = True, cluster: Mapping[str, Any] | None = None) -> pathlib.Path:
    """Generate the dataset of plain ``data`` / ``physics`` settings and ``seed`` (the resolved
    groups of a composed config: :func:`gearnet.config.simulation_settings`).

    Parameters
    ----------
    data, physics : mapping
        The ``data`` and ``physics`` settings, plain and resolved (no interpolations left).
    seed : int
        The dataset's seed.
    out_path : path
        The store to write (atomic; see docs/store.md).
    overwrite : bool
        Replace an existing file.
    progress : bool
        Show a progress bar.
    cluster : mapping, optional
        The ``cluster`` settings (``address``: null, ``local:N`` or ``tcp://host:port``; see
        docs/cluster.md); None: the ``data.n_jobs`` processes of this machine.

    Returns
    -------
    pathlib.Path
        ``out_path``.  The store's ``config_yaml`` attribute holds ``data``, ``physics``,
        ``seed`` and the generator's resolved settings (:func:`settings_yaml`).

    Raises
    ------
    ValueError
        ``data.kind`` is not ``simulated``, or a setting is out of range (naming the key).
    """
    data, physics = dict(data), dict(physics)
    where = ClusterSettings.from_mapping(cluster)
    if data.get("kind") != "simulated":
        raise ValueError(f"data.kind = {data.get('kind')!r}: simulation needs data=simulated")
    gen = GeneratorConfig.from_config(data, physics, seed)
    config_yaml = settings_yaml({"data": data, "physics": physics, "seed": seed, "generator": gen.resolved()})
    return generate(gen, out_path, overwrite=overwrite, progress=progress, config_yaml=config_yaml, cluster=where)


def _yaml_plain(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _yaml_plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_yaml_plain(v) for v in value]
    return value


def settings_yaml(record: Mapping[str, Any]) -> str:
    """``record`` as YAML, byte for byte as ``OmegaConf.to_yaml`` writes it (the format of every
    store's ``config_yaml`` so far): block style, keys in order, tuples as lists, strings that
    read as a number or a boolean quoted.

    Parameters
    ----------
    record : mapping
        Plain values (str, int, float, bool, None, lists, tuples, mappings).

    Returns
    -------
    str
        The YAML text.
    """
    import yaml

    class _Dumper(yaml.Dumper):
        pass

    def _str(dumper, text):
        quoted = text in _YAML_BOOLS or _reads_as_number(text)
        return dumper.represent_scalar("tag:yaml.org,2002:str", text, style="'" if quoted else None)

    _Dumper.add_representer(str, _str)
    return yaml.dump(_yaml_plain(record), default_flow_style=False, allow_unicode=True, sort_keys=False,
                     Dumper=_Dumper)


_YAML_BOOLS = frozenset("y Y yes Yes YES n N no No NO true True TRUE false False FALSE on On ON off Off OFF".split())


def _reads_as_number(text: str) -> bool:
    for kind in (int, float):
        try:
            kind(text)
            return True
        except ValueError:
            pass
    return False


def generate(cfg: GeneratorConfig, out_path: str | os.PathLike, *, overwrite: bool = False,
             progress: bool = True, config_yaml: str | None = None,
             cluster: ClusterSettings | None = None) -> pathlib.Path:
    """Simulate the dataset ``cfg`` and write it to ``out_path`` (atomic; see docs/store.md).

    ``cluster``: where the tasks run (:func:`gearnet.utils.cluster.task_executor`; None: the
    ``n_jobs`` processes of this machine); the store is the same, bit for bit, either way."""
    out_path = pathlib.Path(out_path)
    check_store_size(cfg, out_path)  # before any work: a plan of 10^9 segments takes hours to draw
    plan = build_plan(cfg)
    tasks = _tasks(cfg, plan)
    # the cluster is reached (or refused, in one line) before any work starts
    with task_executor(cluster, cfg.n_jobs, len(tasks), initializer=_worker_init, serial_threads_one=True,
                       announce=show_line if progress else None) as executor:
        return _generate(cfg, out_path, plan, tasks, executor, overwrite, progress, config_yaml)


def _generate(cfg: GeneratorConfig, out_path: pathlib.Path, plan: list[RunSpec], tasks: list, executor,
              overwrite: bool, progress: bool, config_yaml: str | None) -> pathlib.Path:
    import yaml
    from tqdm import tqdm

    from gearnet.store import SignalStoreWriter

    faults = cfg.faults()
    severities = [json.dumps(f.severity(), sort_keys=True) for f in faults]
    resolved = cfg.resolved()
    if cfg.contact.mesh == "contact":
        from ..contact.fast import solver_is_compiled

        if not solver_is_compiled():  # the first simulation compiles it here, in this process
            log.warning("compiling the contact solver once, about two minutes (more on a busy machine); "
                        "later runs reuse it")
    if cfg.sensors is None:
        noise, noise_ref = noise_level(cfg, plan)
    else:  # per channel: SensorLevels travels to the workers as the "noise" of a task
        noise, sensor_ref = sensor_levels(cfg, plan)
        noise_ref = None
    attrs = {
        "seed": cfg.seed,
        "kind": "simulated",
        "config_yaml": config_yaml if config_yaml is not None else yaml.safe_dump(resolved, sort_keys=False),
        "generator_yaml": yaml.safe_dump(resolved, sort_keys=False),
        "fs_internal_hz": cfg.fs_internal_hz,
        "settle_s": resolved["settle_s"],
        "mesh": cfg.contact.mesh,
        "drive": cfg.drive.drive if cfg.contact.mesh == "contact" else "torque_balance",
        "tacho_pulses_per_rev": 1,
        "tacho_shaft": "pinion",
        "tacho_gear_pulses_per_rev": 1,
    }
    if cfg.sensors is not None:
        attrs["sensor_levels_yaml"] = yaml.safe_dump(noise.to_dict(), sort_keys=False)
        attrs["units"] = cfg.sensors.units
        if sensor_ref is not None:
            attrs["sensor_reference_rms_m_per_s2"] = [float(v) for v in sensor_ref]
    elif noise is not None:
        attrs["noise_rms_m_per_s2"] = float(noise)
    if noise_ref is not None:
        attrs["noise_reference_rms_m_per_s2"] = float(noise_ref)
    total = sum(r.n_segments for r in plan)
    with SignalStoreWriter(out_path, fs_hz=cfg.fs_hz, class_names=cfg.class_names,
                           channel_names=cfg.channel_names, segment_samples=cfg.segment_samples,
                           attrs=attrs, overwrite=overwrite,
                           ragged_fields=("tacho_s", "tacho_gear_s")) as writer, \
            tqdm(total=total, unit="seg", desc="simulate", disable=not progress) as bar:
        results = executor.map(_worker, [(cfg, t, noise) for t in tasks])
        for runs, records in zip(tasks, results, strict=True):
            _write(writer, cfg, runs, records, faults, severities)
            bar.update(sum(r.n_segments for r in runs))
    return out_path


def _write(writer, cfg, runs, records, faults, severities) -> None:
    seg = cfg.segment_samples
    for run, rec in zip(runs, records, strict=True):
        n = rec.signals.shape[0]
        writer.append(rec.signals, label=run.label, fault=faults[run.label].name,
                      severity=severities[run.label], run_id=run.run_id, unit_id=run.unit_id,
                      speed_rpm=rec.speed_rpm, load_nm=run.load_nm,
                      start_sample=np.arange(n) * seg,
                      source=f"{cfg.class_names[run.label]}/run{run.run_id:05d}",
                      tacho_s=rec.tacho_s, tacho_gear_s=rec.tacho_gear_s)
