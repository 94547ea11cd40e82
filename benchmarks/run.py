"""Run every benchmark (``make bench``): each ``benchmarks/bench_*.py`` exposes ``main()``.

Each benchmark measures its own baseline in the same run and prints ratios against it; nothing
here asserts a time (the machines are shared and noisy).  ``python benchmarks/run.py NAME`` runs
only ``bench_NAME.py``.
"""

from __future__ import annotations

import importlib.util
import pathlib
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
# benchmark this checkout's gearnet, whatever the environment's editable install points at (with
# several worktrees sharing one virtual environment, a `make setup` in another one re-points it,
# and a bench run from here then timed that tree's code: four dynamics runs of this release did)
sys.path.insert(0, str(HERE.parent))


def main(argv: list[str]) -> int:
    wanted = set(argv)
    failures = 0
    for path in sorted(HERE.glob("bench_*.py")):
        name = path.stem.removeprefix("bench_")
        if wanted and name not in wanted:
            continue
        print(f"\n=== benchmark: {name} ===", flush=True)
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        t0 = time.perf_counter()
        try:
            spec.loader.exec_module(module)
            module.main()
        except Exception as exc:  # report and go on with the others
            failures += 1
            print(f"benchmark {name} failed: {exc!r}", flush=True)
        print(f"=== {name}: {time.perf_counter() - t0:.1f} s ===", flush=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
