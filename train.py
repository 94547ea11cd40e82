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
    from gearnet.training.experiment import run

    metrics = run(cfg, output_dir=HydraConfig.get().runtime.output_dir)
    # The return value is what Hydra sweepers optimise.
    return float(metrics["test"]["accuracy"])


if __name__ == "__main__":
    main()
