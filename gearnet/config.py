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
           "compose_with_file", "plain", "simulation_settings"]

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
    try:
        doc = OmegaConf.load(p)
    except Exception as exc:  # YAML errors
        raise ValueError(f"--config {p}: not a YAML settings file ({exc})") from None
    if not isinstance(doc, DictConfig) or not ({"data", "physics"} & set(doc.keys())):
        raise ValueError(f"--config {p}: expected a mapping with 'base', 'data' and/or 'physics' "
                         f"(as gearnet twin calibrate writes)")
    base = [str(b) for b in (doc.get("base") or [])]
    keys = [o for o in overrides if "." in o.split("=", 1)[0].lstrip("+~")]
    groups = [o for o in overrides if o not in keys]
    cfg = compose(base + groups)
    OmegaConf.set_struct(cfg, False)
    cfg = OmegaConf.merge(cfg, {k: doc[k] for k in ("data", "physics") if k in doc})
    if keys:
        cfg = OmegaConf.merge(cfg, OmegaConf.from_dotlist([k.lstrip("+") for k in keys]))
    return cfg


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
