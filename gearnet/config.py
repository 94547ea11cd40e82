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
