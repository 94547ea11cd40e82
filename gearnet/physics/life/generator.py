"""Record a set of degradation histories (:mod:`.histories`) into a signal store
(``data=histories``, ``gearnet simulate data=histories``).

Every inspection is one run of the dataset generator (:func:`~gearnet.physics.dataset.generator.simulate_runs`):
the contact physics, the unit's own ISO 1328 deviations (unit ``u`` of a one-class dataset, so a
unit keeps its deviations whatever its fault), its runout, the drive, the anti-alias chain and
the measurement noise, simulated from its static start at the inspection's load and speed with
the fault geometry of that inspection.  Its own start angle, gear tooth at mesh 0 and noise seed
are drawn from ``SeedSequence(seed, spawn_key=(HISTORY_KEY, 2, unit, inspection))``.  One
inspection is one segment of ``data.inspection_s`` seconds (>= 10 pinion revolutions, for the
TSA).  The noise level is one absolute level for the whole set, set from the RMS of the first
inspection of the first ``data.noise_reference_runs`` units (healthy, noise-free) at
``data.noise_snr_db``.

The store holds, besides the generator's columns, :data:`~gearnet.store.format.HISTORY_FIELDS`
per inspection and the attribute ``histories_json`` (per unit: mode, initiation, failure,
censored).  Inspections are simulated in ``data.n_jobs`` processes, or on a Dask cluster
(``cluster.address``, :mod:`gearnet.utils.cluster`), and written in unit and time order as they
arrive: the same store wherever they ran.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np

from gearnet.utils.cluster import ClusterSettings, show_line, task_executor

from ..dataset.generator import RunSpec, simulate_runs
from ..dataset.settings import GeneratorConfig
from .histories import HISTORY_CLASSES, HISTORY_KEY, HistorySettings, Inspection, UnitHistory, plan_histories

__all__ = ["HISTORY_GENERATOR_KEYS", "history_generator_config", "history_settings", "generate_histories",
           "inspection_runs", "store_hunting_revolutions"]

log = logging.getLogger("gearnet.physics")

#: the ``data`` keys of a history set that go to the dataset generator as they are
HISTORY_GENERATOR_KEYS = ("fs_hz", "oversample", "speed_rpm", "load_nm", "speed_jitter", "load_jitter",
                          "noise_snr_db", "noise_rms_m_per_s2", "noise_reference_runs", "iso_grade",
                          "settle_time_constants", "n_jobs", "batch_runs", "profile_systematic_share")


def history_generator_config(data: Mapping[str, Any], physics: Mapping[str, Any], seed: Any) -> GeneratorConfig:
    """The dataset generator's settings shared by every inspection: one class (healthy; each
    inspection replaces it with its own fault), ``data.units`` units, one segment of
    ``data.inspection_s`` per run."""
    from ..checks import check_number

    d = dict(data)
    # the two keys the generator would name by its own names (segments_per_class, segment_s)
    units = int(check_number("data", "units", d.get("units"), lo=2, integer=True, what=" (gear sets)"))
    seg = check_number("data", "inspection_s", d.get("inspection_s"), lo=0.0, lo_open=True,
                       what=" (s, the recorded length of one inspection)")
    gen = {k: d[k] for k in HISTORY_GENERATOR_KEYS if k in d}
    gen.update(classes={"healthy": {}}, segments_per_class=units, segment_s=seg, run_s=seg,
               units_per_class=units, protocol="run")
    return GeneratorConfig.from_config(gen, physics, seed)


def history_settings(data: Mapping[str, Any], physics: Mapping[str, Any], seed: Any) -> HistorySettings:
    """The validated plan settings of a ``data`` section of kind ``histories``."""
    cfg = history_generator_config(data, physics, seed)
    return HistorySettings.from_mapping(data, case_depth_m=cfg.case_depth, seed=cfg.seed)


def inspection_runs(cfg: GeneratorConfig, histories: list[UnitHistory]) -> list[tuple[Inspection, RunSpec]]:
    """Every inspection with its :class:`RunSpec` (label 0 of a one-class dataset; its unit's
    runout, its own start angle, noise seed and gear tooth at mesh 0), in unit and time order."""
    z2 = cfg.pair().teeth_gear
    out = []
    for h in histories:
        dv = cfg.unit_deviations(0, h.unit)
        for insp in h.inspections:
            key = (HISTORY_KEY, 2, h.unit, insp.index)
            rng = np.random.default_rng(np.random.SeedSequence(cfg.seed, spawn_key=key))
            phase = float(rng.uniform(0.0, 2 * np.pi))
            noise_seed = int(rng.integers(0, 2**63 - 1))
            gear_offset = int(rng.integers(0, z2))
            ecc = (dv.pinion.runout_m, dv.pinion.runout_phase_rad, dv.gear.runout_m,
                   float(np.mod(dv.gear.runout_phase_rad + 2 * np.pi * gear_offset / z2, 2 * np.pi)))
            out.append((insp, RunSpec(len(out), 0, insp.speed_rpm, insp.load_nm, phase, noise_seed, 1, ecc,
                                      h.unit, h.unit, gear_offset)))
    return out


def store_hunting_revolutions(store) -> int:
    """The hunting-tooth period (pinion revolutions) of the pair a simulated store was made with
    (its ``generator_yaml``; the default pair where the store has none)."""
    import yaml

    from ..mesh.geometry import GearPair

    gear = (yaml.safe_load(store.attrs.get("generator_yaml") or "{}") or {}).get("gear") or {}
    return GearPair(**gear).hunting_period_revolutions


def _tasks(cfg: GeneratorConfig, pairs: list[tuple[Inspection, RunSpec]]) -> list[tuple[GeneratorConfig, list]]:
    """Consecutive inspections of one unit with one fault geometry (its healthy ones), in chunks
    of at most ``batch_runs``; each with the generator settings of that geometry."""
    tasks: list[tuple[str, list]] = []
    for insp, run in pairs:
        key = json.dumps([insp.unit, insp.class_name, insp.fault_params], sort_keys=True)
        if tasks and tasks[-1][0] == key and len(tasks[-1][1]) < cfg.batch_runs:
            tasks[-1][1].append((insp, run))
        else:
            tasks.append((key, [(insp, run)]))
    out = []
    for _, group in tasks:
        insp = group[0][0]
        out.append((dataclasses.replace(cfg, class_names=(insp.class_name,),
                                        class_params=(dict(insp.fault_params),)), group))
    return out


def _worker_init() -> None:
    from gearnet.utils.interrupts import quiet_worker

    quiet_worker()
    os.environ["OMP_NUM_THREADS"] = "1"


def _simulate(args):
    cfg, runs, noise = args
    return simulate_runs(cfg, runs, noise, True)


def _noise_level(cfg: GeneratorConfig, pairs: list) -> tuple[float | None, float | None]:
    """``(noise rms, reference rms)`` [m/s^2]: the set's absolute level (module docstring)."""
    if cfg.noise_rms_m_per_s2 is not None:
        return cfg.noise_rms_m_per_s2, None
    if cfg.noise_snr_db is None:
        return None, None
    firsts = [run for insp, run in pairs if insp.index == 0 and insp.class_name == "healthy"]
    ref = firsts[: cfg.noise_reference_runs]
    healthy = dataclasses.replace(cfg, class_names=("healthy",), class_params=({},))
    sigs = simulate_runs(healthy, ref, 0.0)
    rms = math.sqrt(float(np.mean(np.concatenate([s.ravel() for s in sigs]).astype(float) ** 2)))
    return rms / 10.0 ** (cfg.noise_snr_db / 20.0), rms


def generate_histories(data: Mapping[str, Any], physics: Mapping[str, Any], seed: Any,
                       out_path: str | os.PathLike, *, overwrite: bool = False, progress: bool = True,
                       config_yaml: str | None = None, cluster: Mapping[str, Any] | None = None) -> pathlib.Path:
    """Simulate the history set of ``data`` (kind ``histories``) and write it to ``out_path``.

    Parameters
    ----------
    data, physics : Mapping
        The ``data`` (``configs/data/histories.yaml``) and ``physics`` config sections.
    seed : int
        The set's seed.
    out_path : path
        The store to write (atomic: a temporary file, committed when complete).
    overwrite : bool
        Replace an existing store.
    progress : bool
        Show a progress bar over the inspections.
    config_yaml : str, optional
        The composed config to keep in the store's ``config_yaml`` attribute.
    cluster : mapping, optional
        The ``cluster`` settings (docs/cluster.md); None: the ``data.n_jobs`` processes here.

    Returns
    -------
    pathlib.Path
    """
    where = ClusterSettings.from_mapping(cluster)
    cfg = history_generator_config(data, physics, seed)
    st = HistorySettings.from_mapping(data, case_depth_m=cfg.case_depth, seed=cfg.seed)
    histories = plan_histories(st, cfg.pair())
    pairs = inspection_runs(cfg, histories)
    tasks = _tasks(cfg, pairs)
    # the cluster is reached (or refused, in one line) before any work starts
    with task_executor(where, cfg.n_jobs, len(tasks), initializer=_worker_init,
                       announce=show_line if progress else None) as executor:
        return _generate(cfg, st, histories, pairs, tasks, executor, data, physics, out_path, overwrite,
                         progress, config_yaml)


def _generate(cfg, st, histories, pairs, tasks, executor, data, physics, out_path, overwrite, progress,
              config_yaml) -> pathlib.Path:
    import yaml
    from tqdm import tqdm

    from gearnet.store import SignalStoreWriter

    from ..dataset.generator import settings_yaml

    if cfg.contact.mesh == "contact":
        from ..contact.fast import solver_is_compiled

        if not solver_is_compiled():
            log.warning("compiling the contact solver once, about two minutes (more on a busy machine); "
                        "later runs reuse it")
    noise, noise_ref = _noise_level(cfg, pairs)
    units = [{"unit": h.unit, "mode": h.mode, "initiation_h": h.initiation_h if math.isfinite(h.initiation_h)
              else None, "failure_h": h.failure_h if math.isfinite(h.failure_h) else None,
              "censored": h.censored, "inspections": len(h.inspections)} for h in histories]
    record = {"data": dict(data), "physics": dict(physics), "seed": cfg.seed}
    attrs = {
        "seed": cfg.seed, "kind": "histories",
        "config_yaml": config_yaml if config_yaml is not None else settings_yaml(record),
        "generator_yaml": yaml.safe_dump(cfg.resolved(), sort_keys=False),
        "histories_json": json.dumps(units), "inspection_h": st.inspection_h, "horizon_h": st.horizon_h,
        "fs_internal_hz": cfg.fs_internal_hz, "mesh": cfg.contact.mesh, "drive": cfg.drive.drive,
        "tacho_pulses_per_rev": 1, "tacho_shaft": "pinion", "tacho_gear_pulses_per_rev": 1,
    }
    if noise is not None:
        attrs["noise_rms_m_per_s2"] = float(noise)
    if noise_ref is not None:
        attrs["noise_reference_rms_m_per_s2"] = float(noise_ref)
    args = [(c, [r for _, r in group], noise) for c, group in tasks]
    with SignalStoreWriter(out_path, fs_hz=cfg.fs_hz, class_names=HISTORY_CLASSES, channel_names=cfg.channel_names,
                           segment_samples=cfg.segment_samples, attrs=attrs, overwrite=overwrite,
                           ragged_fields=("tacho_s", "tacho_gear_s"), history=True) as writer, \
            tqdm(total=len(pairs), unit="insp", desc="simulate histories", disable=not progress) as bar:
        def write(group, records):
            for (insp, run), rec in zip(group, records, strict=True):
                writer.append(rec.signals, label=HISTORY_CLASSES.index(insp.class_name), fault=insp.class_name,
                              severity=insp.fault_params, run_id=run.run_id,
                              unit_id=insp.unit, speed_rpm=rec.speed_rpm, load_nm=insp.load_nm,
                              start_sample=np.zeros(1, dtype=np.int64),
                              source=f"unit{insp.unit:03d}/insp{insp.index:03d}",
                              tacho_s=rec.tacho_s, tacho_gear_s=rec.tacho_gear_s, inspection=insp.index,
                              time_h=insp.time_h, true_severity=insp.true_severity, rul_h=insp.rul_h,
                              failure_h=insp.failure_h, censored=int(insp.censored))
            bar.update(len(group))

        for (_, group), records in zip(tasks, executor.map(_simulate, args), strict=True):
            write(group, records)
    return pathlib.Path(out_path)
