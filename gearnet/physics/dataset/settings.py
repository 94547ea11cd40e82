"""A simulated dataset's validated settings: :class:`GeneratorConfig` (``data`` + ``physics`` +
``seed``), the constants it uses and the masses derived from the geometry.

Split from :mod:`gearnet.physics.dataset.generator` (which simulates the plan of :mod:`gearnet.physics.dataset.plan`
and writes the store, and re-exports these names) when the housing sensors, the drive and the
manufacturing deviations together took it past the size limit.  See ``docs/physics.md`` and
``docs/twin.md``.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import check_number as _num
from ..contact.model import ContactModel, ContactSettings, contact_tables
from ..dynamics.drive import DriveSettings, drive_gains, settling_time_s
from ..dynamics.model import GearboxModel, GearboxParams, StiffnessTable
from ..mesh.deviations import (
    SYSTEMATIC_SHARE,
    UnitDeviations,
    check_iso_grade,
    draw_unit_deviations,
    iso1328_tolerances,
)
from ..mesh.faults import FAULT_NAMES, make_fault
from ..mesh.geometry import STEEL_DENSITY_KG_PER_M3, GearPair
from ..mesh.stiffness import mesh_stiffness
from ..sensing.acquisition import ANALYSER_FACTOR, MIN_INTERNAL_RATE_HZ, internal_factor
from ..sensing.sensors import SensorSettings

__all__ = ["GeneratorConfig", "CHANNEL_NAMES", "UNIT_KEY", "SAMPLES_PER_MODE", "CASE_DEPTH_PER_MODULE"]

CHANNEL_NAMES = ("pinion_accel_y_m_per_s2",)
_PHYSICS_EXTRA = (("name", "gear", "stiffness_points_per_rev", "substeps", "case_depth_m",
                   "density_kg_per_m3", "design_load_nm") + ContactSettings.KEYS + DriveSettings.KEYS)
#: first spawn key of the units' seed sequences (never produced by ``SeedSequence.spawn``)
UNIT_KEY = 0x554E4954
#: effective case depth of the case-hardened pinion (m) when physics.case_depth_m is not given:
#: 0.15 m_n, the middle of the 0.1-0.2 m_n commonly recommended for case-carburised gears
CASE_DEPTH_PER_MODULE = 0.15
#: pinion and gear masses and inertias that ``null`` derives from the geometry (solid steel discs)
_DERIVED = {"mass_pinion_kg": ("pinion", "disc_mass_kg"), "mass_gear_kg": ("gear", "disc_mass_kg"),
            "inertia_pinion_kg_m2": ("pinion", "disc_inertia_kg_m2"),
            "inertia_gear_kg_m2": ("gear", "disc_inertia_kg_m2")}
#: the internal rate must hold this many samples per period of the model's highest natural
#: frequency (the default 102.4 kHz holds 10.6 of the 9.7 kHz mode, where the fast path's
#: accuracy is measured)
SAMPLES_PER_MODE = 10.0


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
    sensors: SensorSettings | None = None
    design_load_nm: float | None = None
    profile_systematic_share: float = SYSTEMATIC_SHARE

    @classmethod
    def from_config(cls, data: Mapping, physics: Mapping, seed: Any) -> GeneratorConfig:
        """The validated settings of the ``data`` and ``physics`` config sections.

        Parameters
        ----------
        data : Mapping
            The ``data`` keys: ``classes`` (fault name -> severity overrides), segment and run
            lengths [s], ``fs_hz`` [Hz], speed [rpm], load [N m], jitter, noise, ``iso_grade``,
            units per class, sensors, jobs and batch size.
        physics : Mapping
            The ``physics`` keys: :class:`~gearnet.physics.dynamics.model.GearboxParams`, the gear
            geometry, the contact and drive settings, table sizes, the case depth [m].
        seed : int
            The dataset's seed, >= 0.

        Returns
        -------
        GeneratorConfig
            With ``oversample`` null: the smallest whole factor giving an internal rate of at
            least 102.4 kHz and :data:`SAMPLES_PER_MODE` samples per period of the highest mode.

        Raises
        ------
        ValueError
            One line naming the first key that is missing, unknown, out of range or
            inconsistent with another.
        """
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
        # oversample null: the smallest whole factor that gives an internal rate >= 102.4 kHz and
        # >= SAMPLES_PER_MODE x the model's highest natural frequency (set below), so that any
        # output rate works (data.fs_hz is then only the analyser's rate)
        auto_ovs = d.get("oversample") is None
        ovs = internal_factor(fs) if auto_ovs else _num("data", "oversample", d.get("oversample"),
                                                         lo=1, integer=True)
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
        gear = dict(p.get("gear") or {})
        p = _derive_masses(p, gear)
        gparams = GearboxParams(**{k: v for k, v in p.items() if k not in _PHYSICS_EXTRA})
        ppr = _num("physics", "stiffness_points_per_rev", p.get("stiffness_points_per_rev", 7600),
                   lo=19, integer=True)
        subs = _num("physics", "substeps", p.get("substeps", 1), lo=1, integer=True)
        contact = ContactSettings.from_mapping(p)
        drive = DriveSettings.from_mapping(p)
        held = drive.drive_torque_limit_nm
        if contact.mesh == "contact" and drive.drive == "speed_pi" and not load * (1 + lj) < held:
            raise ValueError(f"data.load_nm = {load:g} N m (up to {load * (1 + lj):g} N m with data.load_jitter = "
                             f"{lj:g}) is more than the drive can hold: its torque limit is "
                             f"physics.drive_torque_limit_nm = {held:g} N m; lower "
                             f"data.load_nm or raise physics.drive_torque_limit_nm")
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
        sensors = SensorSettings.from_mapping(d.get("sensors"))
        design = p.get("design_load_nm")
        if design is not None:
            design = _num("physics", "design_load_nm", design, lo=0, lo_open=True,
                          what=" (N m, the pinion torque the pair is rated for)")
        share = _num("data", "profile_systematic_share", d.get("profile_systematic_share", SYSTEMATIC_SHARE),
                     lo=0, hi=1, what=" (the share of the profile tolerances drawn once per gear)")
        cfg = cls(tuple(names), tuple(params), spc, seg, run, fs, ovs, speed, load, sj, lj, snr,
                  noise_rms, n_ref, grade, settle, n_jobs, batch, gparams, gear, ppr, subs,
                  int(seed), contact, drive, units, case, sensors, design, share)
        runs_per_class = -(-spc // cfg.segments_per_run)
        if units > runs_per_class:
            raise ValueError(f"data.units_per_class = {units}: a class has only {runs_per_class} "
                             f"run(s) (data.segments_per_class = {spc} in runs of "
                             f"{cfg.segments_per_run} segment(s)), and each unit needs one; "
                             f"expected units_per_class <= {runs_per_class}, or more segments")
        if auto_ovs:
            need = max(MIN_INTERNAL_RATE_HZ, SAMPLES_PER_MODE * cfg.highest_mode_hz())
            cfg = dataclasses.replace(cfg, oversample=internal_factor(fs, need))
        cfg.check_physics()
        return cfg

    # -- derived -------------------------------------------------------------------------------
    @property
    def segment_samples(self) -> int:
        """Samples per segment at ``fs_hz`` (``round(segment_s fs_hz)``, at least 1)."""
        return max(1, int(round(self.segment_s * self.fs_hz)))

    @property
    def segments_per_run(self) -> int:
        """Whole segments per simulated run (``floor(run_s / segment_s)``, at least 1)."""
        return max(1, int(math.floor(self.run_s / self.segment_s + 1e-9)))

    @property
    def fs_internal_hz(self) -> float:
        """The simulator's internal rate [Hz]: ``fs_hz * oversample``."""
        return self.fs_hz * self.oversample

    @property
    def channel_names(self) -> tuple[str, ...]:
        """The store's channels: the pinion acceleration, or ``data.sensors``' channels."""
        return CHANNEL_NAMES if self.sensors is None else self.sensors.channel_names

    def installation(self):
        """The housing path of this dataset's installation (``data.sensors``), or None."""
        return None if self.sensors is None else self.sensors.installation(self.seed)

    def pair(self) -> GearPair:
        """The gear pair of ``physics.gear``; ``ValueError`` for an unknown geometry key."""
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
        """One fault per class (:func:`~gearnet.physics.mesh.faults.make_fault` with the class's
        severity overrides), in class order.

        Raises
        ------
        ValueError
            A severity out of range (naming ``data.classes.<name>``), or wear deeper than the
            pinion's hardened case.
        """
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
        """The linear mesh's stiffness over one revolution, one table per class
        (``stiffness_points_per_rev`` points)."""
        pair = self.pair()
        return [StiffnessTable.from_curve(mesh_stiffness(f, pair=pair,
                                                         points_per_rev=self.stiffness_points_per_rev))
                for f in self.faults()]

    def model(self) -> GearboxModel:
        """The 6-DOF model of ``physics`` and :meth:`pair`."""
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
        return draw_unit_deviations(self.pair(), self.iso_grade, np.random.default_rng(ss),
                                    systematic_share=self.profile_systematic_share)

    def iso_tolerances_um(self) -> dict | None:
        """ISO 1328 tolerances (µm) of pinion and gear at ``data.iso_grade`` (None when off)."""
        if self.iso_grade is None:
            return None
        pair = self.pair()
        return {m: dataclasses.asdict(iso1328_tolerances(pair.module_m, 2 * r, self.iso_grade))
                for m, r in (("pinion", pair.pitch_radius_pinion_m), ("gear", pair.pitch_radius_gear_m))}

    def highest_mode_hz(self) -> float:
        """The model's highest undamped natural frequency, linearised at the largest class-mean
        mesh stiffness (Hz)."""
        k_mean = max(t.k_mean for t in self.tables())
        return float(self.model().natural_frequencies_hz(k_mean)[-1])

    def check_physics(self) -> None:
        """Refuse an output rate whose band (``fs / 2.56``, the analyser's anti-alias filter) lies
        below the gear mesh (the recording would hold no mesh: a twin calibrated at a wrong rate),
        and an internal rate that cannot resolve the model's highest natural frequency
        (:data:`SAMPLES_PER_MODE` samples per period).  Otherwise the output rate may be any: the
        analyser keeps ``fs / 2.56`` of whatever the dynamics and the transmission path produce."""
        band_hz = self.fs_hz / ANALYSER_FACTOR
        mesh_hz = self.pair().teeth_pinion * self.speed_rpm * (1 + self.speed_jitter) / 60.0
        if mesh_hz >= band_hz:
            raise ValueError(f"data.fs_hz = {self.fs_hz:g} Hz records up to {band_hz:g} Hz (fs / {ANALYSER_FACTOR:g}), "
                             f"below the gear mesh at {mesh_hz:g} Hz ({self.pair().teeth_pinion} teeth x "
                             f"{self.speed_rpm * (1 + self.speed_jitter) / 60.0:g} Hz): the signal would hold no mesh; "
                             f"expected data.fs_hz > {ANALYSER_FACTOR * mesh_hz:g} Hz")
        k_mean = max(t.k_mean for t in self.tables())
        f_max = self.highest_mode_hz()
        need = SAMPLES_PER_MODE * f_max
        if self.fs_internal_hz < need:
            q_need = int(math.ceil(need / self.fs_hz))
            raise ValueError(
                f"data.oversample = {self.oversample} gives an internal rate of "
                f"{self.fs_internal_hz:g} Hz, which cannot resolve the model's highest natural "
                f"frequency {f_max:.1f} Hz (linearised at mean k_t = {k_mean:.4g} N/m): expected "
                f"oversample >= {q_need} (internal rate >= {need:.0f} Hz = {SAMPLES_PER_MODE:g} x "
                f"f_max), or data.oversample: null (chosen from data.fs_hz)")
        if self.sensors is not None:
            path = self.installation()
            top = max(path.freq_hz + path.sensor_freq_hz)
            if top >= 0.5 * self.fs_internal_hz:
                raise ValueError(f"data.sensors: a mode or sensor resonance at {top:g} Hz lies above "
                                 f"the internal Nyquist frequency {0.5 * self.fs_internal_hz:g} Hz: "
                                 f"expected frequencies below it (raise data.oversample)")
            bg = self.sensors.background
            if (bg.lines or bg.broadband_rms) and self.sensors.relative and "healthy" not in self.class_names:
                raise ValueError("data.sensors.background.relative: true needs a healthy class in "
                                 "data.classes (the levels are multiples of the healthy gear "
                                 "signal's RMS at each sensor)")

    def settle_s(self, tables: list[StiffnessTable] | None = None) -> float:
        """Discarded start-up time: ``settle_time_constants`` x the slowest decay time of the
        linearised model at each class's mean k_t (the contact mesh: with its drive), and of the
        housing path's modes and sensors where there are (``data.sensors``)."""
        mech = self._settle_mechanics_s(tables)
        if self.sensors is None:
            return mech
        return max(mech, self.sensors.settle_s(self.seed, self.settle_time_constants))

    def _settle_mechanics_s(self, tables: list[StiffnessTable] | None = None) -> float:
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
        out["sensors"] = None if self.sensors is None else self.sensors.to_dict(self.seed)
        out["oversample"] = self.oversample
        return out


def _derive_masses(physics: dict, gear: dict) -> dict:
    """``physics`` with every ``null`` pinion/gear mass and inertia derived from the gear
    geometry: solid discs of the pitch radius and face width, density ``physics.density_kg_per_m3``
    (default steel, 7850 kg/m^3; :meth:`GearPair.disc_mass_kg`)."""
    missing = [k for k in _DERIVED if k in physics and physics[k] is None]
    if not missing:
        return physics
    rho = _num("physics", "density_kg_per_m3", physics.get("density_kg_per_m3", STEEL_DENSITY_KG_PER_M3),
               lo=0, lo_open=True)
    try:
        pair = GearPair(**gear)
    except TypeError as exc:
        raise ValueError(f"physics.gear = {gear!r}: {exc}") from None
    out = dict(physics)
    for k in missing:
        which, method = _DERIVED[k]
        out[k] = getattr(pair, method)(which, rho)
    return out
