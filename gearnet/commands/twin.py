"""``gearnet twin calibrate``: a simulated twin of a gearbox from its healthy recordings;
``gearnet twin compare``: the simulated-vs-rig (or twin-vs-rig) tables of docs/physics.md and
docs/twin.md; ``gearnet twin probe speed|broken|static-te``: the physics probes docs/physics.md quotes.

The command composes the Hydra configs; :mod:`gearnet.physics.twin` gets plain settings.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys

__all__ = ["DESCRIPTION", "add_parser", "run"]

DESCRIPTION = """\
Calibrate a simulated twin of a gearbox from healthy recordings only (the usual case in
industry): the shaft period and the mesh order from the recordings' tonal comb (the sampling
rate from --shaft-hz, or the speed from --fs-hz), the mate from the hunting period, the
transfer-path envelope of every channel (housing modes fitted to its spectrum), the shaft-order
lines, the mesh-harmonic share, the kurtosis and the levels. The file written is a settings
file over --base that `gearnet simulate --config FILE` takes, so its faults can be simulated.

example: gearnet twin calibrate ../shared/data/spectraquest-gfd/h30hz*.csv.gz --shaft-hz 30 \\
           --out twin.yaml && gearnet simulate --config twin.yaml --out twin.h5
"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``gearnet twin`` and its actions (``calibrate``, ``compare``, ``probe``) on
    ``subparsers``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``gearnet`` command's sub-parsers.

    Returns
    -------
    argparse.ArgumentParser
        The ``twin`` parser.
    """
    p = subparsers.add_parser("twin", help="a simulated twin of a gearbox from its healthy recordings",
                              description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="twin_command", metavar="ACTION", required=True)
    c = sub.add_parser("calibrate", help="estimate a twin's settings from healthy recordings",
                       description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    c.add_argument("files", nargs="+", metavar="HEALTHY_FILE", help="healthy recordings (CSV, gz, MAT, NPY, WAV)")
    c.add_argument("--out", required=True, type=pathlib.Path, help="the twin's settings file (.yaml)")
    speed = c.add_mutually_exclusive_group(required=True)
    speed.add_argument("--shaft-hz", type=float, default=None,
                       help="speed of the monitored shaft at the lightest load (Hz): the rate follows")
    speed.add_argument("--fs-hz", type=float, default=None, help="sampling rate (Hz): the speed follows")
    c.add_argument("--channels", default=None, help="comma-separated channel names (default: all)")
    c.add_argument("--teeth", type=int, default=None, help="teeth of the monitored gear (default: estimated)")
    c.add_argument("--mate-teeth", type=int, default=None, help="teeth of its mate (default: estimated)")
    c.add_argument("--modes", type=int, default=8, help="housing modes fitted per channel (default 8)")
    c.add_argument("--base", action="append", default=None, metavar="GROUP=OPTION",
                   help="the composition the twin sits on (default data=spectraquest_twin; repeatable)")
    c.add_argument("--name", default=None, help="data.name of the twin (default: the file's stem)")
    c.add_argument("--seed", type=int, default=0, help="seed of the reference runs (default 0)")
    c.add_argument("--reference-runs", type=int, default=4,
                   help="healthy runs of the twin simulated to set the levels (default 4)")
    c.add_argument("--overwrite", action="store_true", help="replace an existing file")
    _add_compare(sub)
    _add_probe(sub)
    return p


def _add_compare(sub) -> None:
    ap = sub.add_parser("compare", help="the simulated-vs-rig indicator table (docs/physics.md)",
                        description="The simulated-vs-rig comparison table of docs/physics.md: per class of a "
                                    "simulated dataset, RMS, kurtosis and crest factor relative to healthy, beside "
                                    "the SpectraQuest broken/healthy ratios.")
    ap.add_argument("--store", help="read this simulated store instead of generating the dataset")
    ap.add_argument("--sq-root", default=None,
                    help="SpectraQuest GFD folder (default: shared/data/spectraquest-gfd beside the repository)")
    ap.add_argument("--write", help="Markdown file whose marked table block is replaced")
    ap.add_argument("--twin", help="a twin store (e.g. gearnet simulate --config twin.yaml): its "
                                   "healthy statistics per channel beside the rig's, instead of "
                                   "the class table (gearnet.physics.twin.compare_twin; markers "
                                   "<!-- twin-table:start/end -->)")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of the dataset (e.g. data=simulated_ideal)")


def _add_probe(sub) -> None:
    ap = sub.add_parser("probe", help="noise-free single runs that docs/physics.md quotes",
                        description="Noise-free single runs that docs/physics.md quotes (gearnet.physics.twin.probes).")
    probes = ap.add_subparsers(dest="probe", metavar="PROBE", required=True)
    sp = probes.add_parser("speed", help="the speed held by each drive over a 2 s run, and its periodicity")
    sp.add_argument("overrides", nargs="*")
    bp = probes.add_parser("broken", help="broken/healthy indicators per height-loss fraction")
    bp.add_argument("fractions", help="comma-separated loss fractions, e.g. 0.1,0.2,0.3")
    bp.add_argument("overrides", nargs="*")
    tp = probes.add_parser("static-te", help="each class's static TE change at the default, rig and design loads")
    tp.add_argument("--loads", default=None, help="comma-separated pinion torques in N m (default: data.load_nm, "
                    "11 and physics.design_load_nm)")
    tp.add_argument("overrides", nargs="*")


def _settings(overrides) -> tuple[dict, dict, object]:
    """Hydra overrides -> the plain ``(data, physics, seed)`` of that composition."""
    from gearnet.config import compose, simulation_settings

    try:
        return simulation_settings(compose(list(overrides)))
    except Exception as exc:  # Hydra override/compose errors -> one-line message
        if exc.__class__.__module__.startswith(("hydra", "omegaconf")):
            raise ValueError(f"bad override(s) {list(overrides)}: {exc}" if overrides else
                             f"the configuration does not compose: {exc}") from None
        raise


def _compare(args) -> int:
    import tempfile

    from gearnet.physics.twin import compare

    command = "gearnet twin compare" + "".join(f" {o}" for o in args.overrides)
    if args.sq_root is None:
        args.sq_root = str(compare.SQ_DEFAULT)
    if args.twin:
        from gearnet.physics.twin import compare_twin as ct

        command += f" --twin {args.twin}"
        if args.write:
            command += f" --write {args.write}"
        twin, facts = ct.twin_stats(args.twin)
        rig = ct.rig_stats(pathlib.Path(args.sq_root), facts["fs_hz"], facts["teeth"])
        text = ct.format_twin_table(twin, facts, rig, command)
        print(text)
        if args.write:
            compare.write_between_markers(pathlib.Path(args.write), text, ct.TWIN_START, ct.TWIN_END)
        return 0
    if args.write:
        command += f" --write {args.write}"
    with tempfile.TemporaryDirectory() as tmp:
        store = args.store
        if store is None:
            from gearnet.physics.dataset.generator import generate_from_settings

            store = pathlib.Path(tmp) / "compare.h5"
            generate_from_settings(*_settings(args.overrides), store, progress=False)
        rows, attrs = compare.simulated_table(store)
    sq = compare.spectraquest_ratios(pathlib.Path(args.sq_root))
    text = compare.format_table(rows, attrs, sq, command)
    print(text)
    if args.write:
        compare.write_between_markers(pathlib.Path(args.write), text)
    return 0


def _probe(args) -> int:
    from gearnet.physics.twin import probes

    if args.probe == "speed":
        print(probes.speed(list(args.overrides), _settings))
    elif args.probe == "static-te":
        loads = None
        if args.loads is not None:
            try:
                loads = [float(v) for v in args.loads.split(",")]
            except ValueError:
                raise ValueError(f"--loads {args.loads!r}: expected comma-separated torques in N m, "
                                 f"e.g. 11,69.6") from None
            for v in loads:
                _positive("--loads", v)
        print(probes.static_te(loads, list(args.overrides), _settings))
    else:
        try:
            fractions = [float(v) for v in args.fractions.split(",")]
        except ValueError:
            raise ValueError(f"fractions {args.fractions!r}: expected comma-separated numbers, e.g. 0.1,0.2") from None
        print(probes.broken(fractions, list(args.overrides), _settings))
    return 0


def _positive(name, value):
    if value is not None and not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} = {value!r}: expected a finite number > 0")


def run(args) -> int:
    """Run the chosen action: ``compare`` (the comparison tables), ``probe`` (a physics probe)
    or ``calibrate`` (a twin's settings file from healthy recordings).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_parser`.

    Returns
    -------
    int
        The action's exit status (0 on success).
    """
    if args.twin_command == "compare":
        return _compare(args)
    if args.twin_command == "probe":
        return _probe(args)
    return _calibrate(args)


#: the fewest samples of a recording a calibration reads (four of its 2048-sample spectrum windows)
MIN_SAMPLES = 4 * 2048


def _check_signal(sig, chans: list[str], path) -> None:
    """One line naming the file for what a calibration cannot read: NaN/inf samples, fewer than
    :data:`MIN_SAMPLES`, a constant channel."""
    import numpy as np

    from gearnet.io.readers import check_finite

    check_finite(sig, chans, path)
    if sig.shape[0] < MIN_SAMPLES:
        raise ValueError(f"{path}: {sig.shape[0]} samples; a calibration needs at least {MIN_SAMPLES} (four "
                         "spectrum windows) to find the speed and the mesh")
    flat = [c for c, v in zip(chans, np.ptp(sig, axis=0), strict=True) if v == 0]
    if flat:
        raise ValueError(f"{path}: channel(s) {flat} constant: no vibration to calibrate from (a dead sensor?); "
                         "leave them out with --channels")


def _calibrate(args) -> int:
    import numpy as np
    import yaml

    from gearnet.io.readers import read_recording, select_channels
    from gearnet.physics.twin.calibration import calibrate
    from gearnet.utils.atomic import write_text

    _positive("--shaft-hz", args.shaft_hz)
    _positive("--fs-hz", args.fs_hz)
    for key in ("teeth", "mate_teeth"):
        v = getattr(args, key)
        if v is not None and v < 5:
            raise ValueError(f"--{key.replace('_', '-')} = {v}: expected an integer >= 5")
    if args.modes < 1:
        raise ValueError(f"--modes = {args.modes}: expected an integer >= 1")
    if args.reference_runs < 1:
        raise ValueError(f"--reference-runs = {args.reference_runs}: expected an integer >= 1")
    from gearnet.utils.atomic import check_output

    # an output that is one of the recordings would replace it with YAML: refused, as by import
    check_output(args.out, inputs=args.files, overwrite=args.overwrite, what="--out")
    channels = [c.strip() for c in args.channels.split(",")] if args.channels else None
    recs, names, rates = [], None, {}
    for f in args.files:
        rec = read_recording(f)
        if rec.fs_hz is not None:  # a file that stores its rate (WAV): that rate, and no other
            if args.fs_hz is not None and not math.isclose(rec.fs_hz, args.fs_hz, rel_tol=1e-9):
                raise ValueError(f"{f}: the file's sampling rate is {rec.fs_hz:g} Hz but --fs-hz {args.fs_hz:g} "
                                 "was given")
            first = next(iter(rates.items()), None)
            if first is not None and not math.isclose(rec.fs_hz, first[1], rel_tol=1e-9):
                raise ValueError(f"{f}: sampling rate {rec.fs_hz:g} Hz, but {first[0]} stores {first[1]:g} Hz")
            rates[f] = rec.fs_hz
        sig, chans = select_channels(rec, channels, f)
        _check_signal(np.asarray(sig, dtype=float), list(chans), f)
        if names is None:
            names = list(chans)
        elif list(chans) != names:
            raise ValueError(f"{f}: channels {list(chans)} differ from the first file's {names}")
        recs.append((pathlib.Path(f).name, np.asarray(sig, dtype=float).T))
        print(f"[twin] read {f}: {recs[-1][1].shape[1]} samples x {len(names)} channel(s)", file=sys.stderr)
    shaft_hz, fs_hz = args.shaft_hz, args.fs_hz
    if rates:
        if len(rates) != len(args.files):
            raise ValueError(f"{len(rates)} of {len(args.files)} recordings store a sampling rate "
                             f"({', '.join(map(str, rates))}): give files of one kind")
        fs_hz, shaft_hz = next(iter(rates.values())), None
        if args.shaft_hz is not None:
            print(f"[twin] the recordings store their rate ({fs_hz:g} Hz): the speed follows from it, "
                  f"not from --shaft-hz {args.shaft_hz:g}", file=sys.stderr)
    base = args.base or ["data=spectraquest_twin"]
    base_data, base_physics, _ = _settings(base)
    out = calibrate(recs, names, shaft_hz=shaft_hz, fs_hz=fs_hz, teeth=args.teeth,
                    mate_teeth=args.mate_teeth, n_modes=args.modes, base_data=base_data,
                    base_physics=base_physics, base=base, seed=args.seed,
                    reference_runs=args.reference_runs)
    out["data"]["name"] = args.name or args.out.stem
    cal = out["calibration"]
    rate_source = ("from --shaft-hz x the shortest period" if fs_hz is None
                   else "stored in the files" if rates else "given")
    head = [
        "# A gearbox twin calibrated by `gearnet twin calibrate` from healthy recordings:",
        "#   " + " ".join(pathlib.Path(f).name for f in args.files),
        f"# shaft period {min(r['period_samples'] for r in cal['recordings']):.2f}-"
        f"{max(r['period_samples'] for r in cal['recordings']):.2f} samples, mesh order "
        f"{cal['mesh_order']}, mate {cal['mate_teeth']} teeth, rate {cal['fs_hz']:.1f} Hz "
        f"({rate_source}).",
        "# Simulate it: gearnet simulate --config THIS_FILE (base, then data/physics here, then overrides).",
        "# 'calibration' is what was measured; gearnet simulate does not read it.",
    ]
    text = "\n".join(head) + "\n" + yaml.safe_dump(out, sort_keys=False)
    write_text(args.out, text)
    for note in cal.get("warnings") or []:
        print(note, file=sys.stderr)
    print(f"[twin] rate {cal['fs_hz']:.2f} Hz, mesh order {cal['mesh_order']}, mate {cal['mate_teeth']} "
          f"teeth; wrote {args.out}", file=sys.stderr)
    return 0
