"""``gearnet verify``: check signal stores against the checksums and content hashes written with them."""

from __future__ import annotations

import argparse
import sys

__all__ = ["add_parser", "run"]

DESCRIPTION = """\
Read every dataset of each store and compare it with the SHA-256 content hashes written with it
(attribute content_sha256); HDF5's Fletcher-32 filter checks each chunk as it is read. Opening a
store checks this by itself only up to 512 MiB of signals; use this command for larger ones.

exit status: 0 every store verified; 2 a store is damaged, unreadable or not a signal store;
3 a store has no content hashes (written before gearnet recorded them) and was not checked.

example: gearnet verify datasets/simulated/default-b46db6f9.h5
"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``gearnet verify`` and its arguments.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The subcommand parsers of :func:`gearnet.cli.build_parser`.
    """
    p = subparsers.add_parser(
        "verify", help="check signal stores for damage (checksums, content hashes)",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("stores", nargs="+", metavar="FILE.h5", help="signal stores")
    return p


def run(args) -> int:
    """Run ``gearnet verify``: each store checked against its checksums and content hashes.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments of :func:`add_parser`.

    Returns
    -------
    int
        0 when every store matched; 3 when a store has no content hashes to check.
    """
    from gearnet.store import SignalStore

    status = 0
    for path in args.stores:
        with SignalStore(path, verify=False) as store:  # a damaged store raises: one-line error
            checked = store.verify(signals=True)
            if checked:
                print(f"{path}: ok ({store.n_segments} segments, every dataset matches its content hash)")
            else:
                print(f"{path}: not checked, the store has no content hashes "
                      f"(written by gearnet {store.attrs.get('gearnet_version', '?')})", file=sys.stderr)
                status = 3
    return status
