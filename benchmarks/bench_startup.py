"""Start-up time of the command line (issue 13 item 17): ``gearnet --version`` and an argument
error, against two baselines measured in the same run: a bare interpreter (``python -c pass``)
and the previous behaviour, importing every subcommand module before parsing.  Median of 7 fresh
interpreters each; target: ``gearnet --version`` under 1 s."""

from __future__ import annotations

import os
import pathlib
import statistics
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
REPEATS = 7

CASES = {
    "python -c pass (interpreter only)": ["-c", "pass"],
    "gearnet --version": ["-m", "gearnet.cli", "--version"],
    "gearnet predict (missing arguments)": ["-m", "gearnet.cli", "predict"],
    "previous: every subcommand imported, then --version": [
        "-c", "import importlib, gearnet.cli as c; "
        "[importlib.import_module('gearnet.commands.' + (v if isinstance(v, str) else v[0])) "
        "for v in c.SUBCOMMANDS.values()]; c.main(['--version'])"],
}


def _time(args: list[str]) -> float:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, check=False)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    base = None
    for name, args in CASES.items():
        t = _time(args)
        base = base or t
        print(f"{name:55s} {t * 1000:8.0f} ms   x{t / base:5.2f} of the bare interpreter", flush=True)


if __name__ == "__main__":
    main()
