"""Locating and composing the project's Hydra configs without relying on the working directory.

The one module below the experiment that knows Hydra and OmegaConf: the anchors (``train.py``,
the commands, the studies' entries) compose here and hand plain values on
(:func:`simulation_settings`, :func:`plain`); nothing in ``physics``, ``io``, ``features``,
``models`` or ``store`` takes a config tree (``tests/test_api_rules.py``).
"""

from __future__ import annotations

import pathlib
from collections.abc import Sequence
from typing import Any

from omegaconf import DictConfig, OmegaConf

__all__ = ["PROJECT_ROOT", "CONFIG_DIR", "VERSION_BASE", "NOT_SIGNAL_KEYS", "settings_tag", "compose",
           "compose_with_file", "load_settings_file", "MAX_SETTINGS_ELEMENTS", "plain", "simulation_settings",
           "cluster_settings"]

PROJECT_ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIG_DIR = PROJECT_ROOT / "configs"
VERSION_BASE = "1.3"

#: ``data`` settings that do not change the simulated signals: names, the split, parallelism
NOT_SIGNAL_KEYS = frozenset({"name", "path", "kind", "n_jobs", "batch_runs", "generate_if_missing",
                             "protocol", "test_fraction", "val_fraction", "test_loads", "load_threshold",
                             "shaft_hz"})


def settings_tag(*, _root_) -> str:
    """8 hex digits of the SHA-256 of the settings that make a simulated store (every ``data``
    key but :data:`NOT_SIGNAL_KEYS`, the whole ``physics`` group, ``seed``): the default store is
    ``datasets/simulated/<data.name>-<tag>.h5``, so a changed setting gets its own file instead of
    a refusal to reuse one made otherwise.  Used as ``${gearnet_settings_tag:}`` in data.path."""
    import hashlib
    import json

    data = {}
    for key in _root_.data:
        if key in NOT_SIGNAL_KEYS:
            continue
        value = _root_.data[key]
        data[key] = OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value
    physics = OmegaConf.to_container(_root_.physics, resolve=True) if "physics" in _root_ else {}
    text = json.dumps({"data": data, "physics": physics, "seed": _root_.get("seed")}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:8]


if not OmegaConf.has_resolver("gearnet_root"):
    OmegaConf.register_new_resolver("gearnet_root", lambda: str(PROJECT_ROOT))
if not OmegaConf.has_resolver("gearnet_settings_tag"):
    OmegaConf.register_new_resolver("gearnet_settings_tag", settings_tag)


def compose(
    overrides: Sequence[str] = (), config_name: str = "train", return_hydra_config: bool = False
) -> DictConfig:
    """Compose ``configs/<config_name>.yaml`` with Hydra overrides (outside ``@hydra.main``).

    ``hydra:`` interpolations are not available here (no Hydra run); ``paths.output_dir`` is
    therefore left unresolved and must not be used by callers of this function, unless they
    ask for ``return_hydra_config`` and fill ``hydra.runtime.output_dir`` themselves (tests).
    """
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    if not CONFIG_DIR.is_dir():
        raise FileNotFoundError(f"gearnet config folder {CONFIG_DIR} not found")
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=VERSION_BASE):
        return hydra_compose(
            config_name=config_name, overrides=list(overrides), return_hydra_config=return_hydra_config
        )


def compose_with_file(path, overrides: Sequence[str] = ()) -> DictConfig:
    """Compose a config from a settings file over its ``base`` composition, as
    ``gearnet twin calibrate`` writes one: ``{base: [group=option, ...], data: {...},
    physics: {...}}``.  The file's ``data`` and ``physics`` are merged over ``base`` plus the
    group overrides (``group=option``); the key overrides (``a.b=value``) come last and win."""
    import pathlib

    p = pathlib.Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"--config {p}: no such file")
    doc = load_settings_file(p)
    base = doc.get("base") or []
    if isinstance(base, str) or not isinstance(base, (list, tuple)):
        raise ValueError(f"--config {p}: base = {base!r}: expected a list of group=option entries")
    base = [str(b) for b in base]
    keys = [o for o in overrides if "." in o.split("=", 1)[0].lstrip("+~")]
    groups = [o for o in overrides if o not in keys]
    cfg = compose(base + groups)
    for group in ("data", "physics"):
        if group in doc:
            _check_known_keys(cfg[group], doc[group], f"--config {p}: {group}")
    OmegaConf.set_struct(cfg, False)
    cfg = OmegaConf.merge(cfg, {k: doc[k] for k in ("data", "physics") if k in doc})
    for key in keys:
        _apply_override(cfg, key)
    return cfg


#: The most YAML elements a settings file may expand to (aliases counted where they expand).
MAX_SETTINGS_ELEMENTS = 100_000


def load_settings_file(path) -> dict[str, Any]:
    """A ``--config`` settings file as plain values, refused quickly when it is no settings file.

    Parameters
    ----------
    path : str or path-like
        The YAML file.

    Returns
    -------
    dict
        Its top-level mapping, with ``data`` and/or ``physics`` mappings (and optionally ``base``).

    Raises
    ------
    ValueError
        Not YAML; more than :data:`MAX_SETTINGS_ELEMENTS` elements once its aliases are expanded
        (an "alias bomb": refused from the node graph, before anything is expanded); not a mapping
        with ``data`` and/or ``physics`` mappings.  The message names the file.
    """
    import pathlib

    import yaml

    p = pathlib.Path(path)
    try:
        root = yaml.compose(p.read_text(), Loader=yaml.SafeLoader)
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ValueError(f"--config {p}: not a YAML settings file ({exc})") from None
    sizes: dict[int, int] = {}

    def expanded(node) -> int:  # elements once every alias is expanded; each node counted once
        key = id(node)
        if key not in sizes:
            sizes[key] = 0  # a recursive alias expands without end
            if isinstance(node, yaml.MappingNode):
                total = 1 + sum(expanded(k) + expanded(v) for k, v in node.value)
            elif isinstance(node, yaml.SequenceNode):
                total = 1 + sum(expanded(v) for v in node.value)
            else:
                total = 1
            sizes[key] = min(total, MAX_SETTINGS_ELEMENTS + 1)
        elif sizes[key] == 0:
            return MAX_SETTINGS_ELEMENTS + 1
        return sizes[key]

    if root is not None and expanded(root) > MAX_SETTINGS_ELEMENTS:
        raise ValueError(f"--config {p}: expands to more than {MAX_SETTINGS_ELEMENTS} YAML elements (nested "
                         "aliases?); a settings file is a few hundred; refused")
    doc = yaml.safe_load(p.read_text())
    if not isinstance(doc, dict) or not ({"data", "physics"} & set(doc)):
        raise ValueError(f"--config {p}: expected a mapping with 'base', 'data' and/or 'physics' "
                         f"(as gearnet twin calibrate writes)")
    for group in ("data", "physics"):
        if group in doc and not isinstance(doc[group], dict):
            raise ValueError(f"--config {p}: {group} = {doc[group]!r}: expected a mapping of settings")
    return doc


def _nearest(key: str, known) -> str:
    import difflib

    near = difflib.get_close_matches(key, [str(k) for k in known], n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""


def _check_known_keys(node: Any, values: Any, where: str) -> None:
    """Refuse a key of ``values`` that the composed ``node`` does not have (recursively, where
    both sides are mappings), naming it and its nearest known key.  Open mappings of the configs
    (``data.classes``, ``physics.gear``, ``data.sensors``: their keys are the user's) are not
    checked below their own level."""
    if not isinstance(values, dict) or not isinstance(node, DictConfig):
        return
    open_nodes = {"classes", "gear", "sensors", "background", "path", "ranges", "calibration"}
    for k, v in values.items():
        if k not in node:
            raise ValueError(f"{where}.{k}: no such key{_nearest(str(k), node.keys())}")
        if str(k) not in open_nodes:
            _check_known_keys(node[k], v, f"{where}.{k}")


def _apply_override(cfg: DictConfig, override: str) -> None:
    """One key override of :func:`compose_with_file`: ``a.b=v`` (an existing key), ``+a.b=v``
    (a new one), ``~a.b`` (delete it); an unknown key is refused naming its nearest known one."""
    text = override.strip()
    if text.startswith("~"):
        key = text[1:].split("=", 1)[0]
        parent, _, leaf = key.rpartition(".")
        node = OmegaConf.select(cfg, parent) if parent else cfg
        if not isinstance(node, DictConfig) or leaf not in node:
            known = node.keys() if isinstance(node, DictConfig) else []
            raise ValueError(f"override {override!r}: no key {key!r} to delete{_nearest(leaf, known)}")
        del node[leaf]
        return
    if "=" not in text:
        raise ValueError(f"override {override!r}: expected key=value, +key=value or ~key")
    add = text.startswith("+")
    key, value = text.lstrip("+").split("=", 1)
    parent, _, leaf = key.rpartition(".")
    node = OmegaConf.select(cfg, parent) if parent else cfg
    if not isinstance(node, DictConfig):
        raise ValueError(f"override {override!r}: {parent!r} is no group of settings")
    if not add and leaf not in node:
        raise ValueError(f"override {override!r}: no key {key!r}{_nearest(leaf, node.keys())}; "
                         f"a new key takes +{key}=...")
    cfg.merge_with(OmegaConf.from_dotlist([f"{key}={value}"]))


def plain(node: Any) -> Any:
    """A config node as plain Python values (dicts, lists, scalars), interpolations resolved;
    anything that is no config node is returned as it is.

    Parameters
    ----------
    node : DictConfig, ListConfig or any
        A node of a composed config, or a plain value.

    Returns
    -------
    dict, list or any
        The resolved container, or ``node`` itself.
    """
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node


def simulation_settings(cfg: DictConfig) -> tuple[dict[str, Any], dict[str, Any], Any]:
    """``(data, physics, seed)`` of a composed config, plain and resolved: what
    :func:`gearnet.physics.dataset.generator.generate_from_settings` and
    :meth:`gearnet.physics.dataset.settings.GeneratorConfig.from_config` take.

    Parameters
    ----------
    cfg : DictConfig
        A composed config with ``data`` and (optionally) ``physics`` and ``seed``.

    Returns
    -------
    tuple
        ``(data, physics, seed)``; ``physics`` is ``{}`` where the config has none.
    """
    physics = plain(cfg.physics) if "physics" in cfg else {}
    return plain(cfg.data), physics, cfg.get("seed")


def cluster_settings(cfg: DictConfig) -> dict[str, Any] | None:
    """The ``cluster`` group of a composed config, plain (None where it has none): where long
    work runs (:class:`gearnet.utils.cluster.ClusterSettings`, docs/cluster.md).

    Parameters
    ----------
    cfg : DictConfig
        A composed config.

    Returns
    -------
    dict or None
    """
    return plain(cfg.cluster) if "cluster" in cfg else None
