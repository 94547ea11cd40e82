"""Locating and composing the project's Hydra configs without relying on the working directory."""

from __future__ import annotations

import pathlib
from collections.abc import Sequence

from omegaconf import DictConfig, OmegaConf

PROJECT_ROOT = pathlib.Path(__file__).resolve().parents[1]
CONFIG_DIR = PROJECT_ROOT / "configs"
VERSION_BASE = "1.3"

if not OmegaConf.has_resolver("gearnet_root"):
    OmegaConf.register_new_resolver("gearnet_root", lambda: str(PROJECT_ROOT))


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
