"""The PHM Society 2009 Data Challenge gearbox, read as published.

Layout of the folder (``../shared/data/phm2009-gearbox``, its README): files
``<case>_<speed>hz_<load>_<acquisition>.zip`` (``spur 1_30hz_High_1.zip``), each a zip of one
whitespace-separated text file of the same name, no header, three columns: the input-side
accelerometer, the output-side accelerometer (Endevco 6259M31, 10 mV/g: both in volts) and a
tachometer of 10 pulses per revolution of the input shaft, at 200 kHz / 3 = 66 666.7 Hz, 4 s a file.

The published facts are constants here (:data:`FS_HZ`, :data:`PULSES_PER_REV`, :data:`CASES`,
:data:`GEARBOXES`: the teeth of each stage, from which
:func:`gearnet.features.shafts.gear_train_shafts` gives the shafts for the per-shaft TSA).
:func:`ensure_store` imports one gearbox's files into a signal store (built on first use under
``datasets/phm2009/``, named by its settings and the folder's files): the two accelerometers as
channels ``input`` and ``output``, the tachometer as pulse times per window, each file one run (so
that a split never puts windows of one file on both sides), the file's case as its label and its
speed as the segments' ``speed_rpm``. The load (``High``/``Low``, no numbers published) and the
acquisition are read back from each segment's source file name with :func:`parse_name`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import pathlib
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

__all__ = ["CASES", "CHANNELS", "FILE_PATTERN", "FS_HZ", "GEARBOXES", "PULSES_PER_REV", "SHAFT_NAMES", "VOLTS_PER_G",
           "Case", "PHM2009Settings", "Recording", "ensure_store", "list_recordings",
           "parse_name", "window_samples"]

#: Sampling rate [Hz]: 200 kHz / 3.
FS_HZ = 200_000.0 / 3.0
#: Tachometer pulses per revolution of the input shaft.
PULSES_PER_REV = 10
#: Accelerometer sensitivity [V/g] (Endevco 6259M31, 10 mV/g).
VOLTS_PER_G = 0.010
#: The file's three columns, in order; the tachometer is not a model channel.
COLUMNS = ("input", "output", "tacho")
CHANNELS = ("input", "output")
FILE_PATTERN = (r"^(?P<case>(?P<gearbox>spur|helical) \d)_(?P<speed_hz>\d+(?:\.\d+)?)hz_(?P<load>High|Low)_"
                r"(?P<acquisition>\d+)\.(?:zip|txt)$")
#: A length no file reaches [samples] (4 s is 266 667): every file is one block, one run.
_WHOLE_FILE = 10**7
#: The importer's view of a name: the case is the label, the speed its speed (the load, which has
#: no number, is left to :func:`parse_name`).
_IMPORT_PATTERN = (FILE_PATTERN.replace("(?P<case>(?P<gearbox>spur|helical) \\d)", "(?P<label>(?:spur|helical) \\d)")
                   .replace("(?P<load>High|Low)", "(?:High|Low)").replace("(?P<acquisition>\\d+)", "\\d+"))


class Case(NamedTuple):
    """One published case of the challenge."""

    gearbox: str
    """``spur`` or ``helical``."""
    label: str
    """Its class name in a store (``healthy`` for the case with every part good)."""
    condition: str
    """The published condition of its parts."""


#: The published table of conditions (every part not named is good).
CASES: dict[str, Case] = {
    "spur 1": Case("spur", "healthy", "all good"),
    "spur 2": Case("spur", "chipped_eccentric", "32T chipped, 48T eccentric"),
    "spur 3": Case("spur", "eccentric", "48T eccentric"),
    "spur 4": Case("spur", "eccentric_broken_bearing",
                   "48T eccentric, 80T broken, ball fault in the input shaft's input-side bearing"),
    "helical 1": Case("helical", "healthy", "all good"),
    "helical 2": Case("helical", "chipped", "24T chipped"),
}

#: Teeth of each stage, (driving, driven), input first: input pinion -> idler gear, idler pinion
#: -> output gear.
GEARBOXES: dict[str, tuple[tuple[int, int], ...]] = {"spur": ((32, 96), (48, 80)), "helical": ((16, 48), (24, 40))}
#: The shafts of both gearboxes, input first.
SHAFT_NAMES = ("input", "idler", "output")


class Recording(NamedTuple):
    """What a file's name says (:func:`parse_name`)."""

    path: pathlib.Path
    case: str
    label: str
    speed_hz: float
    load: str
    acquisition: int


def parse_name(path: str | os.PathLike) -> Recording:
    """The case, class, input speed [Hz], load and acquisition of a PHM 2009 file from its name.

    Raises
    ------
    ValueError
        A name that does not follow ``<case>_<speed>hz_<load>_<acquisition>.zip``, or an
        unpublished case.

    Examples
    --------
    >>> r = parse_name("spur 2_40hz_Low_1.zip")
    >>> r.label, r.speed_hz, r.load, r.acquisition
    ('chipped_eccentric', 40.0, 'Low', 1)
    """
    p = pathlib.Path(path)
    m = re.match(FILE_PATTERN, p.name)
    if m is None:
        raise ValueError(f"{p}: not a PHM 2009 file name (expected e.g. 'spur 1_30hz_High_1.zip')")
    case = m["case"]
    if case not in CASES:
        raise ValueError(f"{p}: case {case!r} is not in the published table {sorted(CASES)}")
    return Recording(p, case, CASES[case].label, float(m["speed_hz"]), m["load"], int(m["acquisition"]))


@dataclass(frozen=True)
class PHM2009Settings:
    """The ``data=phm2009`` settings that define a store.

    Parameters
    ----------
    root : str
        The folder of the published files.
    gearbox : str
        ``spur`` (default) or ``helical``.
    window_revolutions : float
        Window length in revolutions of the input shaft at the slowest speed in the store (>= 1;
        10 by default, for the TSA).
    overlap : float
        Window overlap in [0, 1).
    speeds_hz : tuple of float or None
        The input speeds to import (None: every speed in the folder).
    cases : tuple of str or None
        The cases to import (``("spur 2", "spur 3")``: the chipped 32T against the eccentric 48T
        alone; None: every case of the gearbox); the store's classes are theirs.
    path : str or None
        The store (None: a name derived from the settings under ``cache_dir``).
    cache_dir : str or None
        Where derived store names live (None: ``datasets/phm2009`` of the project).

    Raises
    ------
    ValueError
        A setting out of range, naming its ``data.`` key.
    """

    root: str
    gearbox: str = "spur"
    window_revolutions: float = 10.0
    overlap: float = 0.0
    speeds_hz: tuple[float, ...] | None = None
    cases: tuple[str, ...] | None = None
    path: str | None = None
    cache_dir: str | None = None

    def __post_init__(self) -> None:
        if self.gearbox not in GEARBOXES:
            raise ValueError(f"data.gearbox={self.gearbox!r}: expected one of {sorted(GEARBOXES)}")
        w = self.window_revolutions
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w < 1:
            raise ValueError(f"data.window_revolutions={w!r}: expected a number >= 1 (input-shaft revolutions)")
        if isinstance(self.overlap, bool) or not 0.0 <= float(self.overlap) < 1.0:
            raise ValueError(f"data.overlap={self.overlap!r}: expected a fraction in [0, 1)")
        if self.speeds_hz is not None:
            speeds = tuple(float(v) for v in self.speeds_hz)
            if not speeds or any(not (math.isfinite(v) and v > 0) for v in speeds):
                raise ValueError(f"data.speeds_hz={list(self.speeds_hz)!r}: expected input speeds > 0 in Hz, or null")
            object.__setattr__(self, "speeds_hz", speeds)
        if self.cases is not None:
            cases = (self.cases,) if isinstance(self.cases, str) else tuple(str(c) for c in self.cases)
            own = [c for c, v in CASES.items() if v.gearbox == self.gearbox]
            if len(cases) < 2 or len(set(cases)) != len(cases) or not set(cases) <= set(own):
                raise ValueError(f"data.cases={list(cases)!r}: expected two or more distinct cases of the "
                                 f"{self.gearbox} gearbox {own}, or null (all)")
            object.__setattr__(self, "cases", cases)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> PHM2009Settings:
        """From the plain ``data`` group (keys ``root``, ``gearbox``, ``window_revolutions``,
        ``overlap``, ``speeds_hz``, ``cases``, ``path``, ``cache_dir``; others are left to their users)."""
        root = data.get("root")
        if root in (None, "", "???"):
            raise ValueError("data.root is required: the folder of the PHM 2009 files "
                             "(e.g. data.root=../shared/data/phm2009-gearbox)")
        kw = {k: data[k] for k in ("gearbox", "window_revolutions", "overlap", "speeds_hz", "cases", "path",
                                   "cache_dir")
              if data.get(k) is not None}
        return cls(root=str(root), **kw)


def list_recordings(root: str | os.PathLike, gearbox: str, speeds_hz: Sequence[float] | None = None,
                    cases: Sequence[str] | None = None) -> list[Recording]:
    """The published files of ``gearbox`` in ``root`` (at ``speeds_hz`` and of ``cases`` only, if
    given), sorted.

    Raises
    ------
    FileNotFoundError
        ``root`` is not a folder, or holds no file of that gearbox (at those speeds).
    """
    folder = pathlib.Path(root).expanduser()
    if not folder.is_dir():
        raise FileNotFoundError(f"data.root={str(root)!r} is not a folder")
    found = []
    for p in sorted(folder.iterdir()):
        if p.is_file() and re.match(FILE_PATTERN, p.name):
            rec = parse_name(p)
            if CASES[rec.case].gearbox == gearbox and (speeds_hz is None or rec.speed_hz in speeds_hz) and (
                    cases is None or rec.case in cases):
                found.append(rec)
    if not found:
        at = "" if speeds_hz is None else f" at {list(speeds_hz)} Hz"
        at += "" if cases is None else f" of {list(cases)}"
        raise FileNotFoundError(f"data.root={str(root)!r} holds no PHM 2009 {gearbox} file{at} (files named like "
                                f"'{gearbox} 1_30hz_High_1.zip')")
    return found


def window_samples(window_revolutions: float, slowest_input_hz: float, fs_hz: float = FS_HZ) -> int:
    """Samples of a window of ``window_revolutions`` input-shaft revolutions at the slowest speed.

    Examples
    --------
    >>> window_samples(10, 30.0)
    22223
    """
    return int(math.ceil(window_revolutions * fs_hz / slowest_input_hz - 1e-9))


def _fingerprint(settings: PHM2009Settings, files: list[Recording]) -> str:
    build = {"gearbox": settings.gearbox, "window_revolutions": settings.window_revolutions,
             "overlap": settings.overlap, "speeds_hz": settings.speeds_hz, "gear_train": 1}
    if settings.cases is not None:
        build["cases"] = list(settings.cases)
    stats = [(r.path.name, r.path.stat().st_size, int(r.path.stat().st_mtime)) for r in files]
    return hashlib.sha256(json.dumps({"settings": build, "files": stats}, sort_keys=True).encode()).hexdigest()[:10]


def store_path(settings: PHM2009Settings, files: list[Recording] | None = None) -> pathlib.Path:
    """Where the store of ``settings`` lives (``path`` if given, else a settings-derived name)."""
    if settings.path:
        return pathlib.Path(settings.path).expanduser()
    if files is None:
        files = list_recordings(settings.root, settings.gearbox, settings.speeds_hz, settings.cases)
    if settings.cache_dir:
        cache = pathlib.Path(settings.cache_dir).expanduser()
    else:
        from gearnet.config import PROJECT_ROOT

        cache = PROJECT_ROOT / "datasets" / "phm2009"
    which = "" if settings.cases is None else "_" + "-".join(c.replace(" ", "") for c in settings.cases)
    return cache / (f"phm2009_{settings.gearbox}{which}_r{settings.window_revolutions:g}_ov{settings.overlap:g}"
                    f"_{_fingerprint(settings, files)}.h5")


def ensure_store(settings: PHM2009Settings) -> pathlib.Path:
    """The store of ``settings``, imported from the published files when it is missing.

    Returns
    -------
    pathlib.Path
        The store: channels ``input``, ``output`` (volts, 10 mV/g), tachometer pulses per window
        (10 per input revolution), one run per file, class = case (:data:`CASES`), ``speed_rpm`` =
        60 x the file's input speed, ``source`` = the file name; attribute ``gear_train_json``: the
        teeth of each stage (:data:`GEARBOXES`), the shaft names and the slowest input speed.

    Raises
    ------
    ValueError
        An existing store at ``settings.path`` built from other settings or files, or a file that
        does not read as three columns (the reader's message names it).
    """
    files = list_recordings(settings.root, settings.gearbox, settings.speeds_hz, settings.cases)
    path = store_path(settings, files)
    fingerprint = _fingerprint(settings, files)
    from gearnet.io.importer import import_recordings
    from gearnet.store import store_is_built

    if store_is_built(path, "phm2009_fingerprint", fingerprint):
        return path

    slowest = min(r.speed_hz for r in files)
    labels = [c.label for k, c in CASES.items() if c.gearbox == settings.gearbox
              and (settings.cases is None or k in settings.cases)]
    path.parent.mkdir(parents=True, exist_ok=True)
    return import_recordings(
        [r.path for r in files], path,
        segment_samples=window_samples(settings.window_revolutions, slowest),
        fs_hz=FS_HZ, column_names=COLUMNS, channels=list(CHANNELS), overlap=float(settings.overlap),
        block_samples=_WHOLE_FILE, label_pattern=_IMPORT_PATTERN,
        label_map={case: c.label for case, c in CASES.items()}, class_names=labels,
        tacho_column="tacho", pulses_per_rev=PULSES_PER_REV,
        extra_config={"dataset": "phm2009", "gearbox": settings.gearbox,
                      "window_revolutions": settings.window_revolutions, "phm2009_fingerprint": fingerprint},
        extra_attrs={"phm2009_fingerprint": fingerprint, "gearbox": settings.gearbox, "fs_hz_known": 1,
                     # the teeth, from which features.feature_sets.store_shafts gives the shafts' TSA
                     "gear_train_json": json.dumps({"stages": [list(st) for st in GEARBOXES[settings.gearbox]],
                                                    "names": list(SHAFT_NAMES), "slowest_input_hz": slowest})},
    )
