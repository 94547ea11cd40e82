"""The physics dataset generator: classes x runs x segments, streamed into a signal store.

A dataset is a list of runs (:func:`build_plan`).  Each run is one realisation of one class: its
own initial pinion angle, speed/load jitter, noise seed and gear tooth at mesh 0, all drawn from
``seed`` through ``numpy.random.SeedSequence`` (one child per class, one grandchild per run), so
the same seed gives bit-identical signals whatever ``n_jobs`` is.  A class holds
``data.units_per_class`` physical gear sets (units), each with its own ISO 1328 manufacturing
deviations at ``data.iso_grade`` (:mod:`gearnet.physics.deviations`, drawn from
``SeedSequence(seed, spawn_key=(UNIT_KEY, class, unit))``, independent of the run count); the
class's runs are shared out among its units in consecutive blocks.  A run is simulated from its static
equilibrium, its start-up transient (``settle_time_constants`` x the slowest decay time of the
linearised model) is discarded, and the rest is cut into contiguous, non-overlapping segments.

Runs that share class and speed share the step matrices of :class:`FastSolver` (its periodic
one-revolution-map path, or lock-step stepping where the speed gives no whole number of internal
steps per revolution); tasks of at most ``batch_runs`` runs are fixed by the plan, so results do
not depend on ``n_jobs``.  The recorded signal is the triangle-weighted mean of ``y1''`` around each
internal sample (:func:`~gearnet.physics.acquisition.triangle_average`, anti-aliased), low-passed and
decimated to ``fs_hz``.  Tasks run in
``n_jobs`` processes and their segments are written to the store in plan order as they arrive, so
memory does not grow with the dataset.  See ``docs/physics.md``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
import os
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gearnet.utils.pulses import window_pulses

from .acquisition import (
    ANALYSER_FACTOR,
    add_measurement_noise,
    design_antialias_fir,
    record_acceleration,
    tachometer_pulses,
)
from .checks import check_number as _num
from .contact import ContactModel, ContactSettings, contact_tables
from .deviations import UnitDeviations, check_iso_grade, draw_unit_deviations, iso1328_tolerances
from .drive import DriveSettings, drive_gains, settling_time_s
from .dynamics import GearboxModel, GearboxParams, StiffnessTable, quantize_phase
from .dynamics_fast import FastSolver
from .faults import FAULT_NAMES, make_fault
from .geometry import GearPair

# the plan (runs, their units, tasks) lives in plan.py; re-exported here, where it always was
from .plan import RunSpec, UnitModels, _tasks, build_plan, snap_speed_rpm  # noqa: E402, F401
from .stiffness import mesh_stiffness

__all__ = ["GeneratorConfig", "RunSpec", "RunRecord", "build_plan", "generate", "simulate_runs",
           "snap_speed_rpm", "CHANNEL_NAMES", "UNIT_KEY"]

CHANNEL_NAMES = ("pinion_accel_y_m_per_s2",)
_PHYSICS_EXTRA = (("name", "gear", "stiffness_points_per_rev", "substeps", "case_depth_m")
                  + ContactSettings.KEYS + DriveSettings.KEYS)
#: first spawn key of the units' seed sequences (never produced by ``SeedSequence.spawn``)
UNIT_KEY = 0x554E4954
#: effective case depth of the case-hardened pinion (m) when physics.case_depth_m is not given:
#: 0.15 m_n, the middle of the 0.1-0.2 m_n commonly recommended for case-carburised gears
CASE_DEPTH_PER_MODULE = 0.15


@dataclass(frozen=True)
class GeneratorConfig:
    """Validated generator settings (SI units).  Build with :meth:`from_config`."""

    class_names: tuple[str, ...]
    class_params: tuple[dict, ...]
    segments_per_class: int
    segment_s: float
    run_s: float
    fs_hz: float
    oversample: int
    speed_rpm: float
    load_nm: float
    speed_jitter: float
    load_jitter: float
    noise_snr_db: float | None
    noise_rms_m_per_s2: float | None
    noise_reference_runs: int
    iso_grade: int | None
    settle_time_constants: float
    n_jobs: int
    batch_runs: int
    physics: GearboxParams
    gear: dict
    stiffness_points_per_rev: int
    substeps: int
    seed: int
    contact: ContactSettings = ContactSettings()
    drive: DriveSettings = DriveSettings()
    units_per_class: int = 1
    case_depth_m: float | None = None

    @classmethod
    def from_config(cls, data: Mapping, physics: Mapping, seed: Any) -> GeneratorConfig:
        d = dict(data)
        classes = d.get("classes")
        if not isinstance(classes, Mapping) or not classes:
            raise ValueError(f"data.classes = {classes!r}: expected a mapping fault name -> "
                             f"severity overrides, names from {', '.join(FAULT_NAMES)}")
        names, params = [], []
        for name, over in classes.items():
            over = {} if over is None else dict(over)
            if name not in FAULT_NAMES:
                raise ValueError(f"data.classes: unknown fault {name!r}: expected one of "
                                 f"{', '.join(FAULT_NAMES)}")
            names.append(str(name))
            params.append({k: (float(v) if isinstance(v, float) else v) for k, v in over.items()})
        spc = _num("data", "segments_per_class", d.get("segments_per_class"), lo=1, integer=True)
        seg = _num("data", "segment_s", d.get("segment_s"), lo=0, lo_open=True)
        run = _num("data", "run_s", d.get("run_s"), lo=0, lo_open=True)
        if seg > run:
            raise ValueError(f"data.segment_s = {seg:g} s is longer than a run (data.run_s = "
                             f"{run:g} s): expected segment_s <= run_s")
        fs = _num("data", "fs_hz", d.get("fs_hz"), lo=0, lo_open=True)
        ovs = _num("data", "oversample", d.get("oversample"), lo=1, integer=True)
        speed = _num("data", "speed_rpm", d.get("speed_rpm"), lo=0, lo_open=True)
        load = _num("data", "load_nm", d.get("load_nm"), lo=0, lo_open=True)
        sj = _num("data", "speed_jitter", d.get("speed_jitter", 0.0), lo=0, hi=1, hi_open=True)
        lj = _num("data", "load_jitter", d.get("load_jitter", 0.0), lo=0, hi=1, hi_open=True)
        snr = d.get("noise_snr_db")
        if snr is not None:
            snr = _num("data", "noise_snr_db", snr)
        noise_rms = d.get("noise_rms_m_per_s2")
        if noise_rms is not None:
            noise_rms = _num("data", "noise_rms_m_per_s2", noise_rms, lo=0)
        n_ref = _num("data", "noise_reference_runs", d.get("noise_reference_runs", 4), lo=1,
                     integer=True)
        if snr is not None and noise_rms is None and "healthy" not in classes:
            raise ValueError(f"data.noise_snr_db = {snr!r} needs a healthy reference: the noise level "
                             f"is set once per dataset from the healthy RMS, but data.classes "
                             f"({', '.join(map(str, classes))}) has no 'healthy'; add it or give the "
                             f"absolute level as data.noise_rms_m_per_s2")
        if d.get("runout_iso_grade") is not None:
            raise ValueError(f"data.runout_iso_grade = {d['runout_iso_grade']!r}: replaced by "
                             f"data.iso_grade (ISO 1328 grade of the gears' pitch, profile and "
                             f"runout deviations, 0..12, or null for perfect gears)")
        grade = check_iso_grade(d.get("iso_grade"), "data.iso_grade")
        units = _num("data", "units_per_class", d.get("units_per_class", 1), lo=1, integer=True,
                     what=" (physical gear sets per class)")
        if units < 2 and d.get("protocol") == "unit":
            raise ValueError(f"data.units_per_class = {units} with data.protocol=unit: testing on "
                             f"gears never seen in training needs at least 2 units per class; "
                             f"expected data.units_per_class >= 2, or data.protocol=run")
        settle = _num("data", "settle_time_constants", d.get("settle_time_constants", 7.0),
                      lo=0, lo_open=True)
        n_jobs = _num("data", "n_jobs", d.get("n_jobs", 1), lo=-1, integer=True)
        if n_jobs == 0:
            raise ValueError("data.n_jobs = 0: expected >= 1 (or -1 for all CPU cores)")
        if n_jobs == -1:
            n_jobs = os.cpu_count() or 1
        batch = _num("data", "batch_runs", d.get("batch_runs", 64), lo=1, integer=True)
        p = dict(physics)
        known = {f.name for f in dataclasses.fields(GearboxParams)} | set(_PHYSICS_EXTRA)
        unknown = sorted(set(p) - known)
        if unknown:
            raise ValueError(f"physics: unknown parameter(s) {unknown}: expected "
                             f"{sorted(known)}")
        gparams = GearboxParams(**{k: v for k, v in p.items() if k not in _PHYSICS_EXTRA})
        gear = dict(p.get("gear") or {})
        ppr = _num("physics", "stiffness_points_per_rev", p.get("stiffness_points_per_rev", 7600),
                   lo=19, integer=True)
        subs = _num("physics", "substeps", p.get("substeps", 1), lo=1, integer=True)
        contact = ContactSettings.from_mapping(p)
        drive = DriveSettings.from_mapping(p)
        if grade is not None and contact.mesh != "contact":
            raise ValueError(f"data.iso_grade = {grade!r} needs physics.mesh=contact: the linear "
                             f"mesh has no tooth pairs to carry manufacturing deviations; expected "
                             f"data.iso_grade=null with physics.mesh={contact.mesh}")
        case = p.get("case_depth_m")
        if case is not None:
            case = _num("physics", "case_depth_m", case, lo=0, lo_open=True,
                        what=" (m, the effective case depth of the hardened pinion)")
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed = {seed!r}: expected an integer >= 0")
        cfg = cls(tuple(names), tuple(params), spc, seg, run, fs, ovs, speed, load, sj, lj, snr,
                  noise_rms, n_ref, grade, settle, n_jobs, batch, gparams, gear, ppr, subs,
                  int(seed), contact, drive, units, case)
        runs_per_class = -(-spc // cfg.segments_per_run)
        if units > runs_per_class:
            raise ValueError(f"data.units_per_class = {units}: a class has only {runs_per_class} "
                             f"run(s) (data.segments_per_class = {spc} in runs of "
                             f"{cfg.segments_per_run} segment(s)), and each unit needs one; "
                             f"expected units_per_class <= {runs_per_class}, or more segments")
        cfg.check_physics()
        return cfg

    # -- derived -------------------------------------------------------------------------------
    @property
    def segment_samples(self) -> int:
        return max(1, int(round(self.segment_s * self.fs_hz)))

    @property
    def segments_per_run(self) -> int:
        return max(1, int(math.floor(self.run_s / self.segment_s + 1e-9)))

    @property
    def fs_internal_hz(self) -> float:
        return self.fs_hz * self.oversample

    def pair(self) -> GearPair:
        try:
            return GearPair(**self.gear)
        except TypeError as exc:
            raise ValueError(f"physics.gear = {self.gear!r}: {exc}") from None

    @property
    def case_depth(self) -> float:
        """Effective case depth (m) of the pinion: ``physics.case_depth_m`` or 0.15 m_n."""
        if self.case_depth_m is not None:
            return self.case_depth_m
        return CASE_DEPTH_PER_MODULE * self.pair().module_m

    def faults(self):
        pair = self.pair()
        out = []
        for name, over in zip(self.class_names, self.class_params, strict=True):
            try:
                fault = make_fault(name, pair=pair, **over)
            except ValueError as exc:
                raise ValueError(f"data.classes.{name}: {exc}") from None
            if fault.wear_m > self.case_depth:  # worn through the hardened case: not mild wear
                raise ValueError(f"data.classes.{name}.depth_m = {fault.wear_m:g} m is deeper than "
                                 f"the pinion's hardened case (physics.case_depth_m = "
                                 f"{self.case_depth:g} m): expected 0 <= depth_m <= "
                                 f"{self.case_depth:g} m")
            out.append(fault)
        return out

    def tables(self) -> list[StiffnessTable]:
        pair = self.pair()
        return [StiffnessTable.from_curve(mesh_stiffness(f, pair=pair,
                                                         points_per_rev=self.stiffness_points_per_rev))
                for f in self.faults()]

    def model(self) -> GearboxModel:
        return GearboxModel(self.physics, self.pair())

    def contact_models(self) -> list[ContactModel]:
        """One contact model per class (``physics.mesh=contact``) on perfect gears, turned by
        ``physics.drive``."""
        pair, model = self.pair(), self.model()
        return [ContactModel(model, contact_tables(f, pair, self.contact), self.drive)
                for f in self.faults()]

    def unit_deviations(self, label: int, unit: int) -> UnitDeviations:
        """The manufacturing deviations of unit ``unit`` of class ``label`` (perfect gears when
        ``data.iso_grade`` is null)."""
        ss = np.random.SeedSequence(self.seed, spawn_key=(UNIT_KEY, int(label), int(unit)))
        return draw_unit_deviations(self.pair(), self.iso_grade, np.random.default_rng(ss))

    def iso_tolerances_um(self) -> dict | None:
        """ISO 1328 tolerances (µm) of pinion and gear at ``data.iso_grade`` (None when off)."""
        if self.iso_grade is None:
            return None
        pair = self.pair()
        return {m: dataclasses.asdict(iso1328_tolerances(pair.module_m, 2 * r, self.iso_grade))
                for m, r in (("pinion", pair.pitch_radius_pinion_m), ("gear", pair.pitch_radius_gear_m))}

    def check_physics(self) -> None:
        """Refuse an output rate that cannot resolve the model's highest natural frequency."""
        tables = self.tables()
        model = self.model()
        k_mean = max(t.k_mean for t in tables)
        f_max = float(model.natural_frequencies_hz(k_mean)[-1])
        need = ANALYSER_FACTOR * f_max
        if self.fs_hz < need:
            raise ValueError(
                f"data.fs_hz = {self.fs_hz:g} Hz cannot resolve the model's highest natural "
                f"frequency {f_max:.1f} Hz (linearised at mean k_t = {k_mean:.4g} N/m): expected "
                f"fs_hz >= {need:.0f} Hz ({ANALYSER_FACTOR} x f_max, pass band fs/2.56)")

    def settle_s(self, tables: list[StiffnessTable] | None = None) -> float:
        """Discarded start-up time: ``settle_time_constants`` x the slowest decay time of the
        linearised model at each class's mean k_t (the contact mesh: with its drive)."""
        tables = self.tables() if tables is None else tables
        model = self.model()
        if self.contact.mesh == "linear":
            return max(model.settling_time_s(t.k_mean, self.settle_time_constants) for t in tables)
        gains = drive_gains(self.drive, model)
        return max(settling_time_s(model, t.k_mean, gains, self.settle_time_constants) for t in tables)

    def resolved(self) -> dict:
        """The fully resolved settings (for the store's ``config_yaml``)."""
        out = dataclasses.asdict(self)
        out["physics"] = dataclasses.asdict(self.physics)
        out["class_params"] = [f.severity() for f in self.faults()]
        out["class_names"] = list(self.class_names)
        out["segment_samples"] = self.segment_samples
        out["segments_per_run"] = self.segments_per_run
        out["fs_internal_hz"] = self.fs_internal_hz
        out["settle_s"] = self.settle_s()
        out["contact"] = dataclasses.asdict(self.contact)
        out["drive"] = dataclasses.asdict(self.drive)
        out["iso_tolerances_um"] = self.iso_tolerances_um()
        out["case_depth"] = self.case_depth
        return out


_WORKER_CACHE: dict = {}


def _context(cfg: GeneratorConfig):
    key = (cfg.physics, tuple(sorted(cfg.gear.items())), cfg.class_names,
           tuple(json.dumps(p, sort_keys=True) for p in cfg.class_params),
           cfg.stiffness_points_per_rev, cfg.fs_internal_hz, cfg.substeps,
           cfg.settle_time_constants, cfg.contact, cfg.drive, cfg.seed, cfg.iso_grade,
           cfg.units_per_class)
    if key not in _WORKER_CACHE:
        tables = cfg.tables()
        if cfg.contact.mesh == "linear":
            model = cfg.model()
            k_max = 1.05 * max(t.k_max for t in tables)
            solver = FastSolver(model, cfg.fs_internal_hz * cfg.substeps, k_max)
        else:
            solver = UnitModels(cfg, cfg.contact_models())
        _WORKER_CACHE.clear()
        _WORKER_CACHE[key] = (tables, solver, cfg.settle_s(tables),
                              design_antialias_fir(cfg.oversample, triangle=True))
    return _WORKER_CACHE[key]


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
    float32 array [n_seg, 1, samples] each, or with ``records=True`` one :class:`RunRecord`
    each, in the order of ``runs``.
    ``noise_rms_m_per_s2``: white measurement noise of this absolute level (the dataset's, see
    :func:`noise_level`); ``None``: ``data.noise_rms_m_per_s2``, or, for the linear mesh with
    ``data.noise_snr_db``, the old per-run SNR (only where neither is known)."""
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
    speed)."""
    tables, solver, settle_s, taps = _context(cfg)
    q = cfg.oversample
    seg = cfg.segment_samples
    n_settle, pad = _timing(cfg)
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
        y1 = out["pinion_y"][:, ::subs]
    else:
        from .contact_fast import simulate_contact_batch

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
        y1 = out["pinion_y"][:, : n_rec + 2 * pad + 2]
        t_out = (a_first, out["angles"])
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


def _timing(cfg: GeneratorConfig) -> tuple[int, int]:
    """``(n_settle, pad)`` in internal steps: segment j of a run starts at step
    ``n_settle + oversample * segment_samples * j`` (time 0 = the run's static start); ``pad``
    is the FIR support simulated on each side."""
    _, _, settle_s, taps = _context(cfg)
    q = cfg.oversample
    pad = -(-len(taps) // q) * q  # FIR support on each side, whole output samples
    return max(pad + q, -(-int(math.ceil(settle_s * cfg.fs_internal_hz)) // q) * q), pad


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
    ``10^(snr/20)``; the same level for every class.  ``(None, None)`` without noise."""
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


def generate_from_config(cfg, out_path: str | os.PathLike, *, overwrite: bool = False,
                         progress: bool = True) -> pathlib.Path:
    """Generate the dataset described by a composed Hydra config (``cfg.data``, ``cfg.physics``,
    ``cfg.seed``); the store's ``config_yaml`` attribute holds all three, resolved, plus the
    generator's own resolved settings.  Used by ``gearnet simulate`` and ``train.py``."""
    from omegaconf import OmegaConf

    data = OmegaConf.to_container(cfg.data, resolve=True)
    physics = OmegaConf.to_container(cfg.physics, resolve=True)
    if data.get("kind") != "simulated":
        raise ValueError(f"data.kind = {data.get('kind')!r}: simulation needs data=simulated")
    gen = GeneratorConfig.from_config(data, physics, cfg.seed)
    config_yaml = OmegaConf.to_yaml(OmegaConf.create(
        {"data": data, "physics": physics, "seed": cfg.seed, "generator": gen.resolved()}))
    return generate(gen, out_path, overwrite=overwrite, progress=progress, config_yaml=config_yaml)


def generate(cfg: GeneratorConfig, out_path: str | os.PathLike, *, overwrite: bool = False,
             progress: bool = True, config_yaml: str | None = None) -> pathlib.Path:
    """Simulate the dataset ``cfg`` and write it to ``out_path`` (atomic; see docs/store.md)."""
    import yaml
    from tqdm import tqdm

    from gearnet.store import SignalStoreWriter

    out_path = pathlib.Path(out_path)
    plan = build_plan(cfg)
    tasks = _tasks(cfg, plan)
    faults = cfg.faults()
    severities = [json.dumps(f.severity(), sort_keys=True) for f in faults]
    resolved = cfg.resolved()
    noise, noise_ref = noise_level(cfg, plan)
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
    if noise is not None:
        attrs["noise_rms_m_per_s2"] = float(noise)
    if noise_ref is not None:
        attrs["noise_reference_rms_m_per_s2"] = float(noise_ref)
    total = sum(r.n_segments for r in plan)
    with SignalStoreWriter(out_path, fs_hz=cfg.fs_hz, class_names=cfg.class_names,
                           channel_names=CHANNEL_NAMES, segment_samples=cfg.segment_samples,
                           attrs=attrs, overwrite=overwrite,
                           ragged_fields=("tacho_s", "tacho_gear_s")) as writer, \
            tqdm(total=total, unit="seg", desc="simulate", disable=not progress) as bar:
        if cfg.n_jobs > 1 and len(tasks) > 1:
            ctx = multiprocessing.get_context("spawn")
            from gearnet.utils.interrupts import quiet_pool  # Ctrl-C/SIGTERM: no worker tracebacks

            with quiet_pool(ctx, min(cfg.n_jobs, len(tasks)), initializer=_worker_init) as pool:
                for runs, sigs in zip(tasks, pool.imap(_worker, [(cfg, t, noise) for t in tasks]),
                                      strict=True):
                    _write(writer, cfg, runs, sigs, faults, severities)
                    bar.update(sum(r.n_segments for r in runs))
        else:
            try:
                from threadpoolctl import threadpool_limits
            except ImportError:  # pragma: no cover
                threadpool_limits = None
            limit = threadpool_limits(1) if threadpool_limits else None
            try:
                for runs in tasks:
                    _write(writer, cfg, runs, simulate_runs(cfg, runs, noise, True), faults, severities)
                    bar.update(sum(r.n_segments for r in runs))
            finally:
                if limit is not None:
                    limit.unregister()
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
