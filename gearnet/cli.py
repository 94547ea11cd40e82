"""The ``gearnet`` command line.

Each subcommand lives in its own module under :mod:`gearnet.commands` and exposes
``add_parser(subparsers)`` (registers its arguments) and ``run(args) -> int``.  Modules are
imported lazily so that ``gearnet --help`` stays fast and one broken subcommand cannot take the
others down.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> module under gearnet.commands
SUBCOMMANDS: dict[str, str] = {
    "stiffness": "stiffness",
    "simulate": "simulate",
    "report": "report",
    "rules": "rules",
    "import": "import_recordings",
    "predict": "predict",
    "export": "export",
    "verify": "verify",
}


def _available() -> dict[str, object]:
    modules = {}
    for name, module_name in SUBCOMMANDS.items():
        try:
            modules[name] = importlib.import_module(f"gearnet.commands.{module_name}")
        except ModuleNotFoundError as exc:  # subcommand not built yet
            if exc.name != f"gearnet.commands.{module_name}":
                raise
    return modules


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, object]]:
    parser = argparse.ArgumentParser(
        prog="gearnet",
        description="Gearbox fault detection and diagnosis from vibration.",
    )
    from gearnet import __version__

    parser.add_argument("--version", action="version", version=f"gearnet {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    modules = _available()
    for module in modules.values():
        module.add_parser(sub)
    return parser, modules


def main(argv: list[str] | None = None) -> int:
    parser, modules = build_parser()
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
