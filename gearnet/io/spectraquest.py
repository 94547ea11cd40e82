"""The SpectraQuest Gearbox Fault Diagnostics Simulator recording (NREL / OpenEI submission 623).

Layout of ``data.root`` (see ``../shared/data/README.md``): gzipped CSVs ``h30hzL.csv.gz``
(healthy) and ``b30hzL.csv.gz`` (one broken tooth), where ``30hz`` is the shaft frequency and
``L`` the load in percent; columns ``a1,a2,a3,a4`` (four accelerometers), one header row.

:func:`ensure_store` turns a data config (``configs/data/spectraquest.yaml``) into a signal store
under ``datasets/spectraquest/``, built on first use.  Its file name encodes the window length,
channels, overlap, block length and sampling rate plus a hash of all settings and of the folder's
files (names, sizes, modification times), so stores for different settings never collide and a
changed folder is re-imported.

Sampling rate: the publisher does not state it.  The default ``fs_hz: null`` means "unknown":
the store then records ``fs_hz = 1.0`` (time measured in samples, frequencies in cycles per
sample) and the attribute ``fs_hz_known = 0``.  The 13 time-domain indicators do not depend on the
rate, and nothing in the detection pipeline does.  Set the real rate (``data.fs_hz=...``) for
anything frequency-related; it then is stored as given with ``fs_hz_known = 1``.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import re
from collections.abc import Mapping
from typing import Any

from gearnet.io.importer import import_recordings
from gearnet.io.windowing import resolve_block_samples
from gearnet.store import store_is_built

__all__ = ["BUILD_KEYS", "CHANNELS", "CLASS_NAMES", "DEFAULTS", "FILE_PATTERN", "LABEL_MAP", "PROTOCOLS",
           "available_loads", "ensure_store", "list_files", "resolve_config", "store_path"]

CLASS_NAMES = ["healthy", "broken"]
LABEL_MAP = {"h": "healthy", "b": "broken"}
CHANNELS = ["a1", "a2", "a3", "a4"]
FILE_PATTERN = r"^(?P<label>[hb])(?P<speed_hz>\d+(?:\.\d+)?)hz(?P<load_pct>\d+(?:\.\d+)?)\.csv(?:\.gz)?$"
PROTOCOLS = ("stratified", "leave_loads_out", "train_low_test_high")
STUDY_WINDOWS = (256, 512, 1024, 2048)
PLACEHOLDER_FS_HZ = 1.0
# The settings that define the store (the protocol keys only choose a split of it).
BUILD_KEYS = ("root", "window_samples", "channels", "overlap", "block_samples", "fs_hz")

DEFAULTS: dict[str, Any] = {
    "kind": "spectraquest",
    "root": None,
    "window_samples": 2048,
    "channels": list(CHANNELS),
    "overlap": 0.0,
    "block_samples": None,
    "fs_hz": None,
    "protocol": "stratified",
    "test_fraction": 0.2,
    "test_loads": [],
    "load_threshold": 50.0,
    "cache_dir": None,
    "path": None,
}


def _plain(cfg: Mapping[str, Any] | None) -> dict[str, Any]:
    """The ``data`` settings as a dict (plain values: the caller resolves a config tree, e.g.
    :func:`gearnet.config.plain`)."""
    if cfg is None:
        return {}
    if not isinstance(cfg, Mapping):
        raise ValueError(f"data config must be a mapping, got {type(cfg).__name__}")
    return dict(cfg)


def resolve_config(data_cfg: Mapping[str, Any] | None) -> dict[str, Any]:
    """Validate a SpectraQuest data config and fill in defaults; errors name the ``data.`` key."""
    cfg = {**DEFAULTS, **_plain(data_cfg)}
    # Keys other than DEFAULTS' (e.g. the data module's batch size) are left to their users.
    if cfg["kind"] != "spectraquest":
        raise ValueError(f"data.kind must be 'spectraquest', got {cfg['kind']!r}")
    if cfg["root"] in (None, "", "???"):
        raise ValueError(
            "data.root is required: the folder holding h30hzL.csv.gz / b30hzL.csv.gz "
            "(e.g. data.root=../shared/data/spectraquest-gfd)"
        )
    root = pathlib.Path(str(cfg["root"])).expanduser()
    if not root.is_dir():
        raise FileNotFoundError(f"data.root={cfg['root']!r} is not a folder")
    cfg["root"] = str(root.resolve())
    w = cfg["window_samples"]
    if not isinstance(w, int) or isinstance(w, bool) or w < 2:
        raise ValueError(f"data.window_samples must be an integer >= 2 (study: {STUDY_WINDOWS}), got {w!r}")
    chans = cfg["channels"]
    if isinstance(chans, str):
        chans = [c.strip() for c in chans.split(",") if c.strip()]
    chans = list(chans or [])
    if not chans or any(c not in CHANNELS for c in chans) or len(set(chans)) != len(chans):
        raise ValueError(f"data.channels must be distinct names from {CHANNELS}, got {cfg['channels']!r}")
    cfg["channels"] = chans
    ov = float(cfg["overlap"])
    if not 0.0 <= ov < 1.0:
        raise ValueError(f"data.overlap must be in [0, 1), got {cfg['overlap']!r}")
    cfg["overlap"] = ov
    try:
        cfg["block_samples"] = resolve_block_samples(w, ov, cfg["block_samples"])
    except ValueError as exc:
        raise ValueError(f"data.{exc}") from None
    fs = cfg["fs_hz"]
    if fs is not None:
        if not isinstance(fs, (int, float)) or isinstance(fs, bool) or not fs > 0:
            raise ValueError(f"data.fs_hz must be a positive number in Hz or null (unknown), got {fs!r}")
        cfg["fs_hz"] = float(fs)
    if cfg["protocol"] not in PROTOCOLS:
        raise ValueError(f"data.protocol must be one of {list(PROTOCOLS)}, got {cfg['protocol']!r}")
    ts = float(cfg["test_fraction"])
    if not 0.0 < ts < 1.0:
        raise ValueError(f"data.test_fraction must be in (0, 1), got {cfg['test_fraction']!r}")
    cfg["test_fraction"] = ts
    loads = cfg["test_loads"]
    if loads is None:
        loads = []
    if isinstance(loads, (int, float)):
        loads = [loads]
    try:
        cfg["test_loads"] = [float(v) for v in loads]
    except (TypeError, ValueError):
        raise ValueError(f"data.test_loads must be a list of loads in percent, got {loads!r}") from None
    if cfg["protocol"] == "leave_loads_out" and not cfg["test_loads"]:
        raise ValueError("data.test_loads must list at least one load (percent) for protocol leave_loads_out")
    try:
        cfg["load_threshold"] = float(cfg["load_threshold"])
    except (TypeError, ValueError):
        raise ValueError(f"data.load_threshold must be a load in percent, got {cfg['load_threshold']!r}") from None
    return cfg


def list_files(root: str | os.PathLike) -> list[pathlib.Path]:
    """The recordings in ``root`` that follow the SpectraQuest naming, sorted (h before b ignored)."""
    root = pathlib.Path(root)
    pattern = re.compile(FILE_PATTERN)
    files = sorted(p for p in root.iterdir() if p.is_file() and pattern.match(p.name))
    if not files:
        raise FileNotFoundError(
            f"data.root={str(root)!r} holds no SpectraQuest recordings (files named like "
            "h30hz0.csv.gz / b30hz90.csv.gz)"
        )
    return files


def available_loads(root: str | os.PathLike) -> list[float]:
    """Loads (percent) present in ``root``, sorted."""
    pattern = re.compile(FILE_PATTERN)
    return sorted({float(pattern.match(p.name)["load_pct"]) for p in list_files(root)})


def _fingerprint(cfg: dict[str, Any], files: list[pathlib.Path]) -> str:
    build = {k: cfg[k] for k in BUILD_KEYS}
    stats = [(p.name, p.stat().st_size, int(p.stat().st_mtime)) for p in files]
    blob = json.dumps({"settings": build, "files": stats}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:10]


def store_path(data_cfg: Mapping[str, Any] | None) -> pathlib.Path:
    """Where the store for this config lives (``data.path`` if set, else a settings-derived name)."""
    cfg = resolve_config(data_cfg)
    return _store_path(cfg, list_files(cfg["root"]))


def _store_path(cfg: dict[str, Any], files: list[pathlib.Path]) -> pathlib.Path:
    if cfg["path"]:
        return pathlib.Path(str(cfg["path"])).expanduser()
    if cfg["cache_dir"]:
        cache = pathlib.Path(str(cfg["cache_dir"])).expanduser()
    else:
        from gearnet.config import PROJECT_ROOT

        cache = PROJECT_ROOT / "datasets" / "spectraquest"
    name = (
        f"sq_w{cfg['window_samples']}_{'-'.join(cfg['channels'])}_ov{cfg['overlap']:g}"
        f"_b{cfg['block_samples']}_fs{'unknown' if cfg['fs_hz'] is None else format(cfg['fs_hz'], 'g')}"
        f"_{_fingerprint(cfg, files)}.h5"
    )
    return cache / name


def ensure_store(data_cfg: Mapping[str, Any] | None) -> pathlib.Path:
    """Path of the signal store for a SpectraQuest data config, importing it if it is missing.

    An explicit ``data.path`` that already holds a store built with other settings is refused
    (delete it or choose another path) rather than silently reused.
    """
    cfg = resolve_config(data_cfg)
    files = list_files(cfg["root"])
    path = _store_path(cfg, files)
    fingerprint = _fingerprint(cfg, files)
    if store_is_built(path, "spectraquest_fingerprint", fingerprint):
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    import_recordings(
        files,
        path,
        segment_samples=cfg["window_samples"],
        fs_hz=PLACEHOLDER_FS_HZ if cfg["fs_hz"] is None else cfg["fs_hz"],
        channels=cfg["channels"],
        overlap=cfg["overlap"],
        block_samples=cfg["block_samples"],
        label_pattern=FILE_PATTERN,
        label_map=LABEL_MAP,
        class_names=CLASS_NAMES,
        extra_config={
            "dataset": "spectraquest",
            "data_config": {k: cfg[k] for k in BUILD_KEYS},
            "fs_hz_known": cfg["fs_hz"] is not None,
            "spectraquest_fingerprint": fingerprint,
        },
        extra_attrs={
            "spectraquest_fingerprint": fingerprint,
            "fs_hz_known": int(cfg["fs_hz"] is not None),
        },
    )
    return path
