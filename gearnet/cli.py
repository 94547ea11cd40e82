"""The ``gearnet`` command line.

Each subcommand lives in its own module under :mod:`gearnet.commands` and exposes
``add_parser(subparsers)`` (registers its arguments) and ``run(args) -> int``.  Only the module of
the subcommand being run is imported: ``gearnet --version``, ``gearnet --help`` and argument
errors import no subcommand module (and so neither torch, Lightning nor Hydra), and one broken
subcommand cannot take the others down.  Modules import their heavy dependencies inside ``run``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

# name -> (module under gearnet.commands, one-line help for `gearnet --help`); a plain module
# name (no help) works too.  Registering a subcommand is one entry here.
SUBCOMMANDS: dict[str, tuple[str, str] | str] = {
    "stiffness": ("stiffness", "mesh stiffness k_t over one pinion revolution (healthy + five faults)"),
    "simulate": ("simulate", "simulate the gearbox and write a segmented signal store (HDF5)"),
    "report": ("report", "summarise a sweep: table (markdown, CSV) and accuracy-vs-k plot"),
    "rules": ("rules", "print the fuzzy rules of a trained ANFIS checkpoint"),
    "import": ("import_recordings", "import recordings into a signal store"),
    "predict": ("predict", "predict classes of new recordings with a checkpoint"),
    "export": ("export", "export the inference pipeline (TorchScript or ONNX)"),
    "detectability": ("detectability", "fault-size detectability study: accuracy vs severity per SNR and feature set"),
    "verify": ("verify", "check a signal store's checksums and content hashes"),
    "warmup": ("warmup", "compile the numba kernels once (contact solver, ANFIS epoch) and cache them"),
    "twin": ("twin", "a simulated twin of a gearbox (twin calibrate), simulated-vs-rig tables (twin compare), probes"),
    "transfer": ("transfer", "train on a simulated store only, test on real recordings"),
    "monitor": ("monitoring.monitor", "trend one gearbox's recordings against its own healthy baseline"),
}


def _entry(name: str) -> tuple[str, str]:
    entry = SUBCOMMANDS[name]
    return (entry, "") if isinstance(entry, str) else entry


def _chosen(argv: list[str]) -> str | None:
    """The subcommand named on the command line (the first non-option word), if any."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in SUBCOMMANDS else None
    return None


def build_parser(argv: list[str] | None = None) -> tuple[argparse.ArgumentParser, dict[str, object]]:
    """The parser for ``argv``: the full parser of the subcommand it names, one-line entries for
    the others; returns it with ``{name: module}`` of the imported subcommand module."""
    from gearnet import __version__

    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(
        prog="gearnet",
        description="Gearbox fault detection and diagnosis from vibration.",
    )
    parser.add_argument("--version", action="version", version=f"gearnet {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    chosen = _chosen(argv)
    modules: dict[str, object] = {}
    for name in SUBCOMMANDS:
        module_name, help_text = _entry(name)
        if name == chosen:
            module = importlib.import_module(f"gearnet.commands.{module_name}")
            module.add_parser(sub)
            modules[name] = module
        else:
            sub.add_parser(name, help=help_text, add_help=False)
    return parser, modules


def _stderr_handler():
    import logging

    class StderrHandler(logging.StreamHandler):
        """``[gearnet] message`` on the ``sys.stderr`` of the moment (a test's capture too), for
        warnings, and only while nothing else handles the records (Hydra, a command's own
        ``logging.basicConfig``, pytest): no message is shown twice."""

        _gearnet_cli = True

        def __init__(self):
            super().__init__()
            self.setLevel(logging.WARNING)
            self.setFormatter(logging.Formatter("[gearnet] %(message)s"))
            self.addFilter(lambda record: not logging.getLogger().handlers)

        @property
        def stream(self):
            return sys.stderr

        @stream.setter
        def stream(self, value):
            pass

    return StderrHandler()


def log_to_stderr() -> None:
    """Show the library's warnings (``logging.getLogger("gearnet")`` and its children) on stderr as
    ``[gearnet] message``; informational records stay quiet unless a command asks for them."""
    import logging

    logger = logging.getLogger("gearnet")
    if not any(getattr(h, "_gearnet_cli", False) for h in logger.handlers):
        logger.addHandler(_stderr_handler())


def main(argv: list[str] | None = None) -> int:
    """Run the ``gearnet`` command line.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``gearnet`` (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The subcommand's exit status; 2 (and the help) without a subcommand, 0 when the reader of
        the output went away (``gearnet predict ... | head``).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    log_to_stderr()
    parser, modules = build_parser(argv)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    name = args.command
    try:
        return int(modules[name].run(args) or 0)
    except BrokenPipeError:  # e.g. `gearnet predict ... | head`: the reader went away
        sys.stderr.close()
        return 0
    except (ValueError, KeyError, OSError) as exc:  # OSError: missing, existing, unwritable files
        # Bad input: a clear one-line message, no traceback.
        print(f"gearnet {name}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
