"""``gearnet transfer``: train on a simulated store only, test on real recordings."""

from __future__ import annotations

import argparse
import pathlib
import sys

__all__ = ["DESCRIPTION", "add_parser", "run"]

DESCRIPTION = """\
Sim-to-real evaluation. A detector is trained on a simulated store only (--sim, or simulated
first from a settings file --config such as `gearnet twin calibrate` writes) and tested on every
load of the real recordings in --real (named like the SpectraQuest set: h30hzL / b30hzL). Per
load, model and channel: accuracy, balanced accuracy, confusion matrix and the majority rate of
the test windows; beside it the same chain trained on the recording's other loads (leave one
load out). Writes metrics.json, transfer.md and transfer.csv into --out.

example: gearnet transfer --config twin.yaml --sim datasets/twin.h5 \\
           --real ../shared/data/spectraquest-gfd --out logs/transfer --features gear
"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``gearnet transfer`` and its arguments on ``subparsers``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``gearnet`` command's sub-parsers.

    Returns
    -------
    argparse.ArgumentParser
        The sub-command's parser.
    """
    p = subparsers.add_parser("transfer", help="train on a simulated store only, test on real recordings",
                              description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sim", required=True, type=pathlib.Path,
                   help="the simulated store to train on (written first from --config when missing)")
    p.add_argument("--config", type=pathlib.Path, default=None, metavar="FILE.yaml",
                   help="settings file to simulate --sim from when it does not exist")
    p.add_argument("--real", required=True, type=pathlib.Path, help="folder of the real recordings")
    p.add_argument("--out", required=True, type=pathlib.Path, help="output folder")
    p.add_argument("--features", default="paper", help="feature set: paper, gear or all (default paper)")
    p.add_argument("--k", type=int, default=3, help="Fisher top k per channel (default 3)")
    p.add_argument("--scaling", default="quantile", help="standard, robust, quantile (default) or log")
    p.add_argument("--models", default="anfis,knn,rf,svm", help="comma-separated (default all four)")
    p.add_argument("--channels", default=None, help="comma-separated channels (default: all in both)")
    p.add_argument("--teeth", type=int, default=None, help="teeth of the monitored gear (default: the store's)")
    p.add_argument("--seed", type=int, default=42, help="model seed (default 42)")
    p.add_argument("--no-real-trained", action="store_true", help="skip the leave-one-load-out ceiling")
    p.add_argument("--baseline", default="none", choices=["none", "healthy"],
                   help="healthy: refer every feature to its side's healthy baseline (the recording's per load: "
                        "the first --baseline-fraction of each healthy recording, not scored); default none")
    p.add_argument("--baseline-fraction", type=float, default=0.25,
                   help="share of each healthy recording's windows in its load's baseline (default 0.25)")
    p.add_argument("--overwrite", action="store_true", help="replace the files of an existing, non-empty --out")
    p.add_argument("overrides", nargs="*", help="overrides of --config's composition when simulating")
    return p


def run(args) -> int:
    """Simulate ``--sim`` from ``--config`` where it is missing, compose each model's settings,
    train on the simulated store, test on every load of ``--real`` and print the table.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_parser`.

    Returns
    -------
    int
        0.

    Raises
    ------
    ValueError
        ``--k`` below 1, overrides without ``--config``, an unknown model.
    FileNotFoundError
        A missing ``--sim`` without ``--config``.
    """
    import logging

    from gearnet.config import compose, plain
    from gearnet.studies.transfer import TransferModel, check_models, run_transfer

    logging.basicConfig(level=logging.INFO, format="[transfer] %(message)s", stream=sys.stderr)
    if args.k < 1:
        raise ValueError(f"--k = {args.k}: expected an integer >= 1")
    if args.teeth is not None and args.teeth < 5:
        raise ValueError(f"--teeth = {args.teeth}: expected an integer >= 5 (teeth of the monitored gear)")
    if args.out.exists() and not args.out.is_dir():
        raise NotADirectoryError(f"--out {args.out} is a file: expected a folder")
    if args.out.is_dir() and any(args.out.iterdir()) and not args.overwrite:
        held = sorted(p.name for p in args.out.iterdir())
        raise FileExistsError(f"--out {args.out} exists and holds {held[:6]}; pass --overwrite to replace its files")
    if not args.sim.exists():
        if args.config is None:
            raise FileNotFoundError(f"--sim {args.sim} does not exist; give --config to simulate it")
        from gearnet.config import cluster_settings, compose_with_file, simulation_settings
        from gearnet.physics.dataset.generator import generate_from_settings

        cfg = compose_with_file(args.config, list(args.overrides))
        args.sim.parent.mkdir(parents=True, exist_ok=True)
        print(f"[transfer] simulating {args.sim} from {args.config}", file=sys.stderr)
        generate_from_settings(*simulation_settings(cfg), args.sim, progress=False, cluster=cluster_settings(cfg))
    elif args.config is not None:  # both given: the store must be the one the settings file makes
        from gearnet.config import compose_with_file, simulation_settings
        from gearnet.training.prepare.store import store_setting_differences

        differ = store_setting_differences(*simulation_settings(compose_with_file(args.config, list(args.overrides))),
                                           args.sim)
        if differ is None or differ:
            raise ValueError(f"--sim {args.sim} was not made from --config {args.config} ("
                             + (differ or "the store records no generator settings")
                             + "); give a new --sim path to simulate it, or leave out --config to use the store as is")
    elif args.overrides:
        raise ValueError(f"overrides {args.overrides} apply only when --sim is simulated from --config")
    names = check_models([m.strip() for m in args.models.split(",") if m.strip()])
    # each model as its configs/model option sets it (untuned): composed here, plain values below
    models = []
    for name in names:
        cfg = compose([f"model={name}"])
        models.append(TransferModel.from_mapping({"model": plain(cfg.model), "trainer": plain(cfg.trainer)}))
    channels = [c.strip() for c in args.channels.split(",")] if args.channels else None
    res = run_transfer(args.sim, args.real, args.out, feature_set=args.features, k=args.k,
                       scaling=args.scaling, models=models, channels=channels, teeth=args.teeth,
                       seed=args.seed, real_trained=not args.no_real_trained, baseline=args.baseline,
                       baseline_fraction=args.baseline_fraction)
    print((args.out / "transfer.md").read_text())
    best = max(res["twin"].items(), key=lambda kv: kv[1]["mean_balanced_accuracy"])
    print(f"[transfer] best twin-trained: {best[0]} mean balanced accuracy "
          f"{best[1]['mean_balanced_accuracy']:.3f}; wrote {args.out}", file=sys.stderr)
    return 0
