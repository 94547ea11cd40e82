"""Train and evaluate a gearbox fault classifier: ``python train.py [task=diagnosis] [model=svm] ...``.

Thin entry point: Hydra composes ``configs/train.yaml``; :func:`gearnet.training.experiment.run`
does the work and writes everything into the run directory
(``logs/<task>/runs/<date_time>/``, or ``logs/<task>/multiruns/<date_time>/<job>/`` with ``-m``).
"""

from __future__ import annotations

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

import gearnet.config  # noqa: F401  (registers the ${gearnet_root:} resolver)


@hydra.main(version_base=gearnet.config.VERSION_BASE, config_path="configs", config_name="train")
def main(cfg: DictConfig) -> float:
    from hydra.errors import InstantiationException
    from hydra.types import RunMode
    from omegaconf.errors import OmegaConfBaseException

    from gearnet.training.experiment import run
    from gearnet.training.run_guard import CONFIG_ERRORS, run_guarded

    hc = HydraConfig.get()
    sweep_dir = hc.sweep.dir if hc.mode == RunMode.MULTIRUN else None
    # configuration errors: one line, exit 2, and no run folder left when training never started
    errors = (*CONFIG_ERRORS, OmegaConfBaseException, InstantiationException)
    metrics = run_guarded(lambda: run(cfg, output_dir=hc.runtime.output_dir), hc.runtime.output_dir, sweep_dir,
                          errors=errors)
    # The return value is what Hydra sweepers optimise.
    return float(metrics["test"]["accuracy"])


if __name__ == "__main__":
    main()
