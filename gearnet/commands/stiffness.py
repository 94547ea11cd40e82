"""``gearnet stiffness``: mesh stiffness k_t over one pinion revolution, healthy and five faults.

Prints min / mean / max of k_t per condition (paper Table 1 severities), ``--json`` as
``{condition: {"min": N/m, "mean": N/m, "max": N/m}}``; ``--plot FILE.png`` draws the six curves.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib

import numpy as np

from gearnet.physics import FAULT_NAMES, GearPair, mesh_stiffness

__all__ = ["add_parser", "compute", "plot", "run"]

TITLES = {
    "healthy": "healthy",
    "broken": "broken tooth",
    "crack": "root crack q = 2.34 mm, 45°",
    "chipped": "chipped b = 2.5 mm, z = 8 mm",
    "pitting": "pitting n = 1, r = δ = 1 mm, u = 0.7 mm",
    "wear": "uniform wear 0.2 mm (all pinion teeth)",
}


def add_parser(subparsers) -> None:
    """Register ``gearnet stiffness`` and its arguments.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The subcommand parsers of :func:`gearnet.cli.build_parser`.
    """
    p = subparsers.add_parser(
        "stiffness",
        help="mesh stiffness k_t over one pinion revolution (healthy + five faults)",
        description=(
            "Potential-energy mesh stiffness of the 19/48 spur pair (Habbouche et al. 2025, "
            "Eqs. 1-31) for the healthy pinion and its five faults at the paper's severities. "
            "Prints min/mean/max of k_t in N/m per condition. The angle is the pinion rotation, "
            "0 when the faulty tooth enters mesh."
        ),
    )
    p.add_argument("--json", action="store_true",
                   help='print {condition: {"min", "mean", "max"}} (N/m) as JSON instead of a table')
    p.add_argument("--plot", metavar="FILE.png", type=pathlib.Path,
                   help="draw k_t over one revolution for every condition into this PNG")
    p.add_argument("--points-per-rev", type=int, default=3600,
                   help="angle samples per pinion revolution (default 3600)")
    p.add_argument("--foundation", action="store_true",
                   help="add the Sainsot (2004) fillet-foundation compliance (not in the paper)")


def compute(points_per_rev: int = 3600, foundation: bool = False) -> dict:
    """The mesh stiffness of every fault condition on the default gear pair.

    Parameters
    ----------
    points_per_rev : int, default 3600
        Pinion angles per revolution.
    foundation : bool, default False
        Whether to add the Sainsot fillet-foundation compliance.

    Returns
    -------
    dict
        Fault name (:data:`~gearnet.physics.mesh.faults.FAULT_NAMES`) ->
        :class:`~gearnet.physics.mesh.stiffness.MeshStiffness`.
    """
    pair = GearPair()
    return {name: mesh_stiffness(name, pair=pair, points_per_rev=points_per_rev, foundation=foundation)
            for name in FAULT_NAMES}


def plot(curves: dict, path: pathlib.Path) -> None:
    """Write the stiffness curves of :func:`compute` as one PNG figure (a panel per condition).

    Parameters
    ----------
    curves : dict
        The result of :func:`compute`.
    path : pathlib.Path
        The figure's file, ending in ``.png``.

    Raises
    ------
    ValueError
        If ``path`` does not end in ``.png``.
    FileNotFoundError
        If the folder of ``path`` does not exist.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if path.suffix.lower() != ".png":
        raise ValueError(f"--plot {path}: expected a file name ending in .png")
    if not path.parent.exists():
        raise FileNotFoundError(f"--plot {path}: directory {path.parent} does not exist")
    healthy = curves["healthy"]
    deg = np.degrees(healthy.angle_rad)
    fig, axes = plt.subplots(3, 2, figsize=(12, 9), sharex=True, sharey=True)
    for ax, name in zip(axes.ravel(), FAULT_NAMES, strict=True):
        if name != "healthy":
            ax.plot(deg, healthy.k_n_per_m / 1e8, color="0.65", lw=0.9, label="healthy")
        ax.plot(deg, curves[name].k_n_per_m / 1e8, color="C3" if name != "healthy" else "C0", lw=1.0,
                label=name)
        ax.set_title(TITLES[name], fontsize=10)
        if name not in ("healthy", "wear"):  # zoom on the faulty tooth's engagement
            inset = ax.inset_axes([0.42, 0.08, 0.3, 0.38])
            sel = deg <= 40.0
            inset.plot(deg[sel], healthy.k_n_per_m[sel] / 1e8, color="0.65", lw=0.9)
            inset.plot(deg[sel], curves[name].k_n_per_m[sel] / 1e8, color="C3", lw=1.0)
            inset.set_xlim(0, 40)
            inset.tick_params(labelsize=7)
            inset.set_title("0-40°", fontsize=7, pad=2)
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    span = math.degrees(healthy.pair.engagement_span_rad)
    for ax in axes[-1]:
        ax.set_xlabel("pinion angle θ₁ (deg), 0 = faulty tooth enters mesh")
        ax.set_xlim(0, 360)
        ax.set_xticks(np.arange(0, 361, 60))
    for ax in axes[:, 0]:
        ax.set_ylabel("k_t (10⁸ N/m)")
    title = "Mesh stiffness, 19/48 spur pair"
    if healthy.foundation:
        title += " (with Sainsot fillet foundation)"
    fig.suptitle(f"{title}; faulty tooth in mesh for θ₁ ∈ [0°, {span:.1f}°]")
    fig.tight_layout()
    from gearnet.utils.atomic import save_figure

    save_figure(fig, path, dpi=120)
    plt.close(fig)


def run(args: argparse.Namespace) -> int:
    """Run ``gearnet stiffness``: the mesh stiffness of every fault condition, as a table (or
    JSON) and optionally a figure.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_parser`.

    Returns
    -------
    int
        The exit status (0 on success).
    """
    curves = compute(args.points_per_rev, args.foundation)
    stats = {name: curve.stats() for name, curve in curves.items()}
    if args.plot is not None:
        plot(curves, args.plot)
    if args.json:
        print(json.dumps(stats, indent=2))
    else:
        healthy_mean = stats["healthy"]["mean"]
        print(f"{'condition':10s} {'min N/m':>12s} {'mean N/m':>12s} {'max N/m':>12s} {'Δmean %':>8s}")
        for name, s in stats.items():
            print(f"{name:10s} {s['min']:12.4e} {s['mean']:12.4e} {s['max']:12.4e} "
                  f"{100 * (s['mean'] / healthy_mean - 1):8.2f}")
        if args.plot is not None:
            print(f"plot written to {args.plot}")
    return 0
