"""The settings of a gear train: its stages (meshes) and shafts, validated once.

A train of ``N`` stages has ``N + 1`` shafts in series: the input shaft (shaft 0) carries the
pinion of stage 1; shaft ``i`` (``0 < i < N``) carries the gear of stage ``i`` and the pinion of
stage ``i + 1``; the output shaft (shaft ``N``) the gear of stage ``N``.  The motor drives the
input shaft and the brake holds the output shaft, each through a coupling.

* :class:`StageSpec` - one mesh: tooth counts, module, face width, pressure angle, the contact
  keys that differ from the train's (relief, backlash), the fault of its pinion, the runout of
  its pinion and gear (eccentricity beyond the grade is the fault class ``eccentricity``) and
  the angle of its pinion's tooth 0 on its shaft.
* :class:`TrainShaft` - one shaft: its bearing stiffness and damping (each gear sits on the
  bearing next to it, along its mesh's line of action) and its torsional inertia (``None``: the
  sum of its gears' solid-disc inertias, as the single pair derives them).
* :class:`TrainSettings` - the stages, shafts, motor and load inertias, couplings, mesh damping,
  contact and drive settings; :meth:`TrainSettings.from_mapping` reads a ``physics.train``
  mapping, every error one line naming its key.

Floor 4 of :mod:`gearnet.physics` (see :mod:`gearnet.physics.train`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..checks import check_number
from ..contact.model import ContactSettings
from ..dynamics.drive import DriveSettings
from ..mesh.faults import FAULT_NAMES
from ..mesh.geometry import STEEL_DENSITY_KG_PER_M3, GearPair

__all__ = ["StageSpec", "TrainShaft", "TrainSettings", "STAGE_FAULTS", "SECTION"]

SECTION = "physics.train"
#: the fault kinds of a stage: those of :func:`gearnet.physics.mesh.faults.make_fault` (on the
#: stage's pinion) and ``eccentricity`` (runout beyond the grade, ``runout_um`` on ``member``)
STAGE_FAULTS = (*FAULT_NAMES, "eccentricity")
_CONTACT_STAGE_KEYS = ("backlash_um", "tip_relief_kind", "tip_relief_um", "tip_relief_length")


def _int(key: str, value, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
        raise ValueError(f"{key} = {value!r}: expected an integer >= {lo}")
    return int(value)


@dataclass(frozen=True)
class StageSpec:
    """One mesh of the train (``physics.train.stages[i]``; SI units in the names).

    ``teeth_pinion`` (driving, on shaft ``i``), ``teeth_gear`` (driven, on shaft ``i + 1``),
    ``module_m``, ``face_width_m``, ``pressure_angle_deg``: the standard full-depth spur pair
    (:class:`~gearnet.physics.mesh.geometry.GearPair`).  ``contact``: the
    :class:`~gearnet.physics.contact.model.ContactSettings` keys of this mesh that differ from the
    train's (``backlash_um``, ``tip_relief_kind``, ``tip_relief_um``, ``tip_relief_length``).
    ``fault`` with ``fault_params``: a fault of the pinion of this stage
    (:func:`~gearnet.physics.mesh.faults.make_fault`), or ``eccentricity`` with
    ``{"runout_um": e, "member": "pinion" | "gear", "phase_rad": phi}``: a runout added to the
    member's own.  ``runout_pinion_um``, ``runout_gear_um`` and their phases (rad): the runout of
    each gear (``e sin(theta + phi)`` along the line of action).  ``mesh_phase_rad``: the angle of
    the pinion's tooth 0 from its shaft's angle 0.  ``mass_pinion_kg``, ``mass_gear_kg``:
    ``None`` derives them from the geometry (solid steel discs of the pitch radius).
    """

    teeth_pinion: int
    teeth_gear: int
    module_m: float = 3.2e-3
    face_width_m: float = 0.016
    pressure_angle_deg: float = 20.0
    contact: Mapping = field(default_factory=dict)
    fault: str = "healthy"
    fault_params: Mapping = field(default_factory=dict)
    runout_pinion_um: float = 0.0
    runout_gear_um: float = 0.0
    runout_phase_pinion_rad: float = 0.0
    runout_phase_gear_rad: float = 0.0
    mesh_phase_rad: float = 0.0
    mass_pinion_kg: float | None = None
    mass_gear_kg: float | None = None

    def check(self, key: str) -> None:
        """Raise a one-line ``ValueError`` naming ``key.<field>`` for a value out of range."""
        _int(f"{key}.teeth_pinion", self.teeth_pinion, 5)
        _int(f"{key}.teeth_gear", self.teeth_gear, 5)
        for name, lo in (("module_m", 0.0), ("face_width_m", 0.0)):
            check_number(key, name, getattr(self, name), lo=lo, lo_open=True, what=" (m)")
        check_number(key, "pressure_angle_deg", self.pressure_angle_deg, lo=0.0, lo_open=True, hi=45.0,
                     hi_open=True, what=" (deg)")
        for name in ("runout_pinion_um", "runout_gear_um"):
            check_number(key, name, getattr(self, name), lo=0.0, what=" (µm)")
        for name in ("runout_phase_pinion_rad", "runout_phase_gear_rad", "mesh_phase_rad"):
            check_number(key, name, getattr(self, name))
        for name in ("mass_pinion_kg", "mass_gear_kg"):
            if getattr(self, name) is not None:
                check_number(key, name, getattr(self, name), lo=0.0, lo_open=True, what=" (kg)")
        if not isinstance(self.contact, Mapping):
            raise ValueError(f"{key}.contact = {self.contact!r}: expected a mapping of "
                             f"{', '.join(_CONTACT_STAGE_KEYS)}")
        unknown = sorted(set(self.contact) - set(_CONTACT_STAGE_KEYS))
        if unknown:
            raise ValueError(f"{key}.contact.{unknown[0]}: not a per-stage key; expected one of "
                             f"{', '.join(_CONTACT_STAGE_KEYS)}")
        if self.fault not in STAGE_FAULTS:
            raise ValueError(f"{key}.fault = {self.fault!r}: expected one of {', '.join(STAGE_FAULTS)}")
        if not isinstance(self.fault_params, Mapping):
            raise ValueError(f"{key}.fault_params = {self.fault_params!r}: expected a mapping")
        if self.fault == "eccentricity":
            params = dict(self.fault_params)
            unknown = sorted(set(params) - {"runout_um", "member", "phase_rad"})
            if unknown:
                raise ValueError(f"{key}.fault_params.{unknown[0]}: expected runout_um, member, phase_rad")
            check_number(f"{key}.fault_params", "runout_um", params.get("runout_um"), lo=0.0, lo_open=True,
                         what=" (µm of runout beyond the grade)")
            if params.get("member", "pinion") not in ("pinion", "gear"):
                raise ValueError(f"{key}.fault_params.member = {params['member']!r}: expected pinion or gear")
            check_number(f"{key}.fault_params", "phase_rad", params.get("phase_rad", 0.0))
        try:
            pair = self.pair()
        except ValueError as exc:
            raise ValueError(f"{key}: {exc}") from None
        if self.fault not in ("healthy", "eccentricity"):
            from ..mesh.faults import make_fault

            try:
                make_fault(self.fault, pair=pair, **dict(self.fault_params))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{key}.fault_params: {exc}") from None

    def pair(self) -> GearPair:
        """The stage's gear pair: the default material, addendum and dedendum; the default bores
        (10 mm pinion, 25 mm gear) where they fit, else half the root radius."""
        m = float(self.module_m)
        root_p, root_g = 0.5 * m * self.teeth_pinion - 1.25 * m, 0.5 * m * self.teeth_gear - 1.25 * m
        return GearPair(module_m=m, teeth_pinion=int(self.teeth_pinion), teeth_gear=int(self.teeth_gear),
                        pressure_angle_rad=math.radians(float(self.pressure_angle_deg)),
                        face_width_m=float(self.face_width_m), bore_radius_pinion_m=min(0.010, 0.5 * root_p),
                        bore_radius_gear_m=min(0.025, 0.5 * root_g))

    def runout(self) -> tuple[float, float, float, float]:
        """``(e1 m, phi1 rad, e2 m, phi2 rad)`` of the pinion and the gear, the ``eccentricity``
        fault's runout added to its member's (phases of the fault where the member has none)."""
        e1, p1 = self.runout_pinion_um * 1e-6, float(self.runout_phase_pinion_rad)
        e2, p2 = self.runout_gear_um * 1e-6, float(self.runout_phase_gear_rad)
        if self.fault == "eccentricity":
            fp = dict(self.fault_params)
            e, ph = float(fp["runout_um"]) * 1e-6, float(fp.get("phase_rad", 0.0))
            # two runouts of one gear add as phasors
            if fp.get("member", "pinion") == "pinion":
                z = e1 * complex(math.cos(p1), math.sin(p1)) + e * complex(math.cos(ph), math.sin(ph))
                e1, p1 = abs(z), math.atan2(z.imag, z.real)
            else:
                z = e2 * complex(math.cos(p2), math.sin(p2)) + e * complex(math.cos(ph), math.sin(ph))
                e2, p2 = abs(z), math.atan2(z.imag, z.real)
        return e1, p1, e2, p2


@dataclass(frozen=True)
class TrainShaft:
    """One shaft (``physics.train.shafts[i]``): ``bearing_stiffness_n_per_m`` and
    ``bearing_damping_n_s_per_m`` of the bearing under each of its gears (the single pair's
    6.56e8 N/m and 1.8e3 N s/m), ``inertia_kg_m2`` its torsional inertia with its gears
    (``None``: the sum of its gears' solid-disc inertias)."""

    bearing_stiffness_n_per_m: float = 6.56e8
    bearing_damping_n_s_per_m: float = 1.8e3
    inertia_kg_m2: float | None = None

    def check(self, key: str) -> None:
        """Raise a one-line ``ValueError`` naming ``key.<field>`` for a value out of range."""
        check_number(key, "bearing_stiffness_n_per_m", self.bearing_stiffness_n_per_m, lo=0.0, lo_open=True)
        check_number(key, "bearing_damping_n_s_per_m", self.bearing_damping_n_s_per_m, lo=0.0)
        if self.inertia_kg_m2 is not None:
            check_number(key, "inertia_kg_m2", self.inertia_kg_m2, lo=0.0, lo_open=True)


@dataclass(frozen=True)
class TrainSettings:
    """A gear train (``physics.train``): ``stages`` (at least one; a train proper has two or more),
    ``shafts`` (``None``: ``len(stages) + 1`` default shafts), the motor's and the load's inertias
    (kg m^2; the single pair's 0.0021 and 0.0105), the two couplings' stiffness and damping (N m/rad,
    N m s/rad), ``mesh_damping_s`` (``c = mesh_damping_s k`` per pair), ``density_kg_per_m3`` of
    the derived masses, ``iso_grade`` (ISO 1328 grade of every gear's deviations, ``None``:
    perfect gears), ``contact`` and ``drive`` (the train's contact and drive settings; a stage's
    own ``contact`` keys override them)."""

    stages: tuple[StageSpec, ...]
    shafts: tuple[TrainShaft, ...] | None = None
    inertia_motor_kg_m2: float = 0.0021
    inertia_load_kg_m2: float = 0.0105
    coupling_stiffness_n_m_per_rad: float = 4.4e4
    coupling_damping_n_m_s_per_rad: float = 1.0
    mesh_damping_s: float = 0.6e-5
    density_kg_per_m3: float = STEEL_DENSITY_KG_PER_M3
    iso_grade: int | None = None
    contact: ContactSettings = field(default_factory=ContactSettings)
    drive: DriveSettings = field(default_factory=DriveSettings)

    def __post_init__(self) -> None:
        stages = tuple(self.stages) if isinstance(self.stages, Sequence) else None
        if not stages:
            raise ValueError(f"{SECTION}.stages = {self.stages!r}: expected a list of one stage or more")
        object.__setattr__(self, "stages", stages)
        for i, st in enumerate(stages):
            if not isinstance(st, StageSpec):
                raise ValueError(f"{SECTION}.stages[{i}] = {st!r}: expected a stage (StageSpec)")
            st.check(f"{SECTION}.stages[{i}]")
        shafts = (tuple(TrainShaft() for _ in range(len(stages) + 1)) if self.shafts is None
                  else tuple(self.shafts))
        if len(shafts) != len(stages) + 1:
            raise ValueError(f"{SECTION}.shafts: {len(shafts)} shafts for {len(stages)} stages: expected "
                             f"{len(stages) + 1} (input, intermediate, output)")
        for i, sh in enumerate(shafts):
            if not isinstance(sh, TrainShaft):
                raise ValueError(f"{SECTION}.shafts[{i}] = {sh!r}: expected a shaft (TrainShaft)")
            sh.check(f"{SECTION}.shafts[{i}]")
        object.__setattr__(self, "shafts", shafts)
        for name in ("inertia_motor_kg_m2", "inertia_load_kg_m2", "coupling_stiffness_n_m_per_rad",
                     "density_kg_per_m3"):
            check_number(SECTION, name, getattr(self, name), lo=0.0, lo_open=True)
        for name in ("coupling_damping_n_m_s_per_rad", "mesh_damping_s"):
            check_number(SECTION, name, getattr(self, name), lo=0.0)
        if self.iso_grade is not None:
            from ..mesh.deviations import check_iso_grade

            check_iso_grade(self.iso_grade, f"{SECTION}.iso_grade")

    @property
    def n_stages(self) -> int:
        """Number of meshes."""
        return len(self.stages)

    def stage_contact(self, i: int) -> ContactSettings:
        """The contact settings of stage ``i``: the train's, with the stage's own keys."""
        try:
            return dataclasses.replace(self.contact, **dict(self.stages[i].contact))
        except ValueError as exc:
            raise ValueError(f"{SECTION}.stages[{i}].contact: {exc}") from None

    @property
    def ratio(self) -> float:
        """Output speed over input speed, ``prod z_pinion / z_gear``."""
        return float(np.prod([s.teeth_pinion / s.teeth_gear for s in self.stages]))

    @classmethod
    def from_mapping(cls, cfg: Mapping) -> TrainSettings:
        """The settings of a ``physics.train`` mapping: ``stages`` (a list of mappings of
        :class:`StageSpec` fields), ``shafts`` (a list of :class:`TrainShaft` fields, or absent),
        the scalar keys of this class, ``contact`` and ``drive`` (mappings of their settings'
        keys).  Unknown keys are errors naming the key."""
        if not isinstance(cfg, Mapping):
            raise ValueError(f"{SECTION} = {cfg!r}: expected a mapping")
        known = {f.name for f in dataclasses.fields(cls)}
        for k in cfg:
            if k not in known:
                raise ValueError(f"{SECTION}.{k}: unknown key; expected one of {', '.join(sorted(known))}")
        kw = {k: v for k, v in cfg.items() if v is not None}
        stages = kw.get("stages")
        if not isinstance(stages, Sequence) or isinstance(stages, (str, bytes)) or not stages:
            raise ValueError(f"{SECTION}.stages = {stages!r}: expected a list of one stage or more")
        kw["stages"] = tuple(_build(StageSpec, f"{SECTION}.stages[{i}]", s) for i, s in enumerate(stages))
        if "shafts" in kw:
            shafts = kw["shafts"]
            if not isinstance(shafts, Sequence) or isinstance(shafts, (str, bytes)):
                raise ValueError(f"{SECTION}.shafts = {shafts!r}: expected a list of shafts")
            kw["shafts"] = tuple(_build(TrainShaft, f"{SECTION}.shafts[{i}]", s) for i, s in enumerate(shafts))
        if "contact" in kw:
            kw["contact"] = ContactSettings.from_mapping(_mapping(f"{SECTION}.contact", kw["contact"]))
        if "drive" in kw:
            kw["drive"] = DriveSettings.from_mapping(_mapping(f"{SECTION}.drive", kw["drive"]))
        return cls(**kw)


def _mapping(key: str, value) -> Mapping:
    if not isinstance(value, Mapping):
        raise ValueError(f"{key} = {value!r}: expected a mapping")
    return value


def _build(kind, key: str, value):
    value = _mapping(key, value)
    names = [f.name for f in dataclasses.fields(kind)]
    for k in value:
        if k not in names:
            raise ValueError(f"{key}.{k}: unknown key; expected one of {', '.join(names)}")
    if kind is StageSpec:
        for k in ("teeth_pinion", "teeth_gear"):
            if k not in value:
                raise ValueError(f"{key}.{k}: missing (every stage names its tooth counts)")
    return kind(**{k: v for k, v in value.items() if v is not None or k.startswith("mass_")})
