"""``gearnet simulate``: generate the simulated dataset (6-DOF gearbox model) into a signal store."""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

__all__ = ["add_parser", "plot_classes", "rate_text", "run"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``gearnet simulate`` and its arguments on ``subparsers``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``gearnet`` command's sub-parsers.

    Returns
    -------
    argparse.ArgumentParser
        The sub-command's parser.
    """
    p = subparsers.add_parser(
        "simulate",
        help="simulate the gearbox and write a segmented signal store (HDF5)",
        description=(
            "Simulate classes x runs x segments of the 6-DOF gearbox model and write them to an "
            "HDF5 signal store.  Settings come from configs/data/simulated.yaml and "
            "configs/physics/*.yaml; override them Hydra-style, e.g. "
            "`gearnet simulate --out /tmp/x.h5 data.segments_per_class=20 seed=1` or "
            "`physics=recalled`.  See docs/physics.md."
        ),
    )
    p.add_argument("--out", type=pathlib.Path, default=None,
                   help="output file (default: data.path, datasets/simulated/<data.name>-<settings hash>.h5)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    p.add_argument("--plot", type=pathlib.Path, default=None, metavar="FILE.png",
                   help="also draw one segment per class and its spectrum (paper Fig. 14)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--config", type=pathlib.Path, default=None, metavar="FILE.yaml",
                   help="a settings file over its base composition (gearnet twin calibrate writes "
                        "one); overrides still apply on top")
    p.add_argument("overrides", nargs="*", help="Hydra overrides (key=value, group=option)")
    return p


def run(args) -> int:
    """Compose the settings (``--config`` file, overrides), generate the store and report it.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_parser`.

    Returns
    -------
    int
        0, or 130 / the signal's exit code when stopped (nothing is then written).

    Raises
    ------
    ValueError
        A bad override, a data group other than ``simulated``, an output that exists (without
        ``--overwrite``) or cannot be written.
    """
    from gearnet.config import cluster_settings, compose, compose_with_file, simulation_settings
    from gearnet.physics.dataset.generator import generate_from_settings

    try:
        cfg = (compose(list(args.overrides)) if getattr(args, "config", None) is None
               else compose_with_file(args.config, list(args.overrides)))
    except Exception as exc:  # Hydra override/compose errors -> one-line message
        if exc.__class__.__module__.startswith(("hydra", "omegaconf")):
            raise ValueError(f"bad override(s) {list(args.overrides)}: {exc}" if args.overrides else
                             f"the configuration does not compose: {exc}") from None
        raise
    kind = cfg.data.get("kind")
    if kind not in ("simulated", "histories"):
        raise ValueError(f"data.kind = {kind!r}: gearnet simulate needs data=simulated (or one of its variants) "
                         f"or data=histories")
    from gearnet.utils.atomic import check_output
    from gearnet.utils.interrupts import Terminated, exit_on_termination

    # exists (without --overwrite), a folder, unwritable: refused before any work; the store is
    # committed exclusively at the end, so a second writer started meanwhile cannot replace it
    settings_file = [args.config] if getattr(args, "config", None) is not None else []
    out = check_output(args.out if args.out is not None else cfg.data.path, inputs=settings_file,
                       overwrite=args.overwrite, what="--out" if args.out is not None else "data.path")

    t0 = time.perf_counter()
    cpu0 = _cpu_seconds()
    try:
        with exit_on_termination():  # SIGTERM unwinds: temporary file removed, workers stopped
            if kind == "histories":
                from gearnet.physics.life.generator import generate_histories

                generate_histories(*simulation_settings(cfg), out, overwrite=args.overwrite,
                                   progress=not args.no_progress, cluster=cluster_settings(cfg))
            else:
                generate_from_settings(*simulation_settings(cfg), out, overwrite=args.overwrite,
                                       progress=not args.no_progress, cluster=cluster_settings(cfg))
    except (KeyboardInterrupt, Terminated) as exc:
        why = exc.signal_name if isinstance(exc, Terminated) else "Ctrl-C"
        print(f"gearnet simulate: stopped by {why}; nothing written to {out}", file=sys.stderr)
        return exc.code if isinstance(exc, Terminated) else 130
    wall = time.perf_counter() - t0
    cpu = _cpu_seconds() - cpu0
    from gearnet.store import SignalStore

    with SignalStore(out) as store:
        n = len(store)
        print(f"wrote {out}: {n} segments x {store.segment_samples} samples at "
              f"{store.fs_hz:g} Hz, classes {store.class_names} "
              f"({rate_text(n, wall)})", file=sys.stderr)
        if kind == "histories":
            print(f"{n} inspections in {wall:.1f} s wall, {cpu:.1f} s of CPU (this process and its workers): "
                  f"{n / max(cpu, 1e-9):.3g} inspections per CPU second", file=sys.stderr)
        if args.plot is not None:
            plot_classes(store, args.plot)
            print(f"wrote {args.plot}", file=sys.stderr)
    return 0


def _cpu_seconds() -> float:
    """User + system CPU time of this process and of its finished children (the workers) [s]."""
    import resource

    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def rate_text(n_segments: int, wall_s: float) -> str:
    """``"339.7 s, 0.353 segments/s"``: three significant digits, so a slow first run (the solver
    compiled once) does not read "0 segments/s"."""
    rate = n_segments / wall_s if wall_s > 0 else float("inf")
    return f"{wall_s:.1f} s, {rate:.3g} segments/s"


def plot_classes(store, path: pathlib.Path) -> None:
    """One segment per class (time signal) and its amplitude spectrum, as the paper's Fig. 14."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    labels = store.labels
    names = store.class_names
    fs = store.fs_hz
    fig, axes = plt.subplots(len(names), 2, figsize=(11, 1.9 * len(names)), squeeze=False)
    for c, name in enumerate(names):
        idx = np.flatnonzero(labels == c)
        ax_t, ax_f = axes[c]
        if idx.size == 0:
            ax_t.set_title(f"{name}: no segments")
            continue
        x = store.read(int(idx[0]))[0].astype(np.float64)
        t = np.arange(x.size) / fs
        ax_t.plot(t * 1e3, x, lw=0.5)
        ax_t.set_ylabel(f"{name}\nm/s²")
        spec = np.abs(np.fft.rfft(x * np.hanning(x.size))) * 2 / np.sum(np.hanning(x.size))
        f = np.fft.rfftfreq(x.size, 1 / fs)
        ax_f.semilogy(f / 1e3, spec + 1e-12, lw=0.5)
        ax_f.set_xlim(0, fs / 2e3)
        ax_f.set_ylabel("m/s²")
    axes[-1, 0].set_xlabel("time (ms)")
    axes[-1, 1].set_xlabel("frequency (kHz)")
    axes[0, 0].set_title("pinion vertical acceleration, one segment per class")
    axes[0, 1].set_title("amplitude spectrum (Hann)")
    fig.tight_layout()
    from gearnet.utils.atomic import save_figure

    save_figure(fig, path, dpi=110)
    plt.close(fig)
