"""``gearnet warmup``: compile the numba kernels once, so that no later run waits for them.

The contact solver (:mod:`gearnet.physics.contact.fast`, about two minutes to compile), the
gear-train solver (:mod:`gearnet.physics.train.fast`, about half a minute) and the hybrid ANFIS
epoch on grid rule bases (:mod:`gearnet.models.anfis._kernels`) are numba functions with
``cache=True``: the first call compiles them and writes the machine code next to their sources
(``__pycache__``, or ``NUMBA_CACHE_DIR``), later processes load it in about a second.  ``make
setup`` runs this command as its own step, so the first ``make train`` (which simulates the
default dataset and trains ANFIS) starts on compiled code.  It simulates a few samples of one run
and fits a 3-input ANFIS on a handful of points (the same argument types as real runs, so the
cached signatures are the ones real runs use); nothing is written except numba's cache.  Run it
again after upgrading numba or moving the checkout (the cache is keyed on them).
"""

from __future__ import annotations

import argparse
import time

__all__ = ["add_parser", "warm_contact", "warm_train", "warm_anfis", "run"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``gearnet warmup`` and its arguments.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The subcommand parsers of :func:`gearnet.cli.build_parser`.
    """
    return subparsers.add_parser(
        "warmup", help="compile the numba kernels once (contact solver, ANFIS epoch) and cache them",
        description=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter,
    )


def warm_contact() -> None:
    """One short contact simulation: compiles (or loads) the contact solver."""
    from gearnet.physics.contact.fast import simulate_contact_batch
    from gearnet.physics.contact.model import ContactModel, ContactSettings, contact_tables
    from gearnet.physics.dynamics.model import GearboxModel
    from gearnet.physics.mesh.faults import make_fault
    from gearnet.physics.mesh.geometry import GearPair

    cm = ContactModel(GearboxModel(), contact_tables(make_fault("healthy"), GearPair(), ContactSettings()))
    simulate_contact_batch(cm, speed_rpm=1200.0, load_nm=11.0, phase_rad=[0.0], fs_hz=102_400.0, n_steps=4)


def warm_train() -> None:
    """One short two-stage train simulation with runout: compiles (or loads) the gear-train solver
    (:mod:`gearnet.physics.train.kernel`, about half a minute)."""
    from gearnet.physics.train.fast import simulate_train_batch
    from gearnet.physics.train.model import TrainModel
    from gearnet.physics.train.settings import StageSpec, TrainSettings

    tm = TrainModel.from_settings(TrainSettings(stages=(StageSpec(19, 48, runout_gear_um=5.0), StageSpec(23, 41))))
    simulate_train_batch(tm, speed_rpm=1200.0, load_nm=11.0, phase_rad=[0.0], fs_hz=102_400.0, n_steps=4)


def warm_anfis() -> None:
    """Two hybrid epochs of a 3-input grid ANFIS, with each step rule: compiles the epoch kernels."""
    import torch

    from gearnet.models.anfis.hybrid import HybridTrainer
    from gearnet.models.anfis.layer import ANFISLayer

    g = torch.Generator().manual_seed(0)
    X = torch.randn(64, 3, generator=g, dtype=torch.float64)
    Y = torch.nn.functional.one_hot((X[:, 0] > 0).long(), 2).double()
    for rule in ("matlab", "adam"):
        layer = ANFISLayer(3, 2, n_mfs=2).init_from_data(X)
        HybridTrainer(layer, step_rule=rule, ridge=1e-3).fit(X, Y, epochs=2)


def run(args) -> int:
    """Run ``gearnet warmup``: the contact solver and the ANFIS epoch kernels compiled (or
    loaded from numba's cache), one line each.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_parser`.

    Returns
    -------
    int
        The exit status (0 on success).
    """
    for name, fn in (("contact solver", warm_contact), ("gear-train solver", warm_train),
                     ("ANFIS epoch kernels", warm_anfis)):
        t0 = time.perf_counter()
        fn()
        print(f"gearnet warmup: {name} ready ({time.perf_counter() - t0:.1f} s)", flush=True)
    return 0
