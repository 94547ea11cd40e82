#!/usr/bin/env bash
# Build the peer-benchmark environment .venv-bench (at the repository root) for
# benchmarks/bench_anfis.py.  The peers are never runtime dependencies of gearnet.
#   bash benchmarks/peers/setup_env.sh            # uses python3.11, or $PYTHON
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
PYTHON="${PYTHON:-python3.11}"
VENV="${VENV_BENCH:-$ROOT/.venv-bench}"
command -v "$PYTHON" >/dev/null 2>&1 || { echo "error: $PYTHON not found (set PYTHON=...)" >&2; exit 1; }
test -x "$VENV/bin/python" || "$PYTHON" -m venv "$VENV"
PIP="$VENV/bin/python -m pip"
$PIP install -q --upgrade pip
# torch first, pinned: on these machines it is a CPU wheel; a bare `torch` pulls several GB of CUDA.
$PIP install -q torch==2.13.0
$PIP install -q -r "$ROOT/benchmarks/peers/requirements.txt"
# xanfis pins numpy<=1.26 and pandas<2.2; it runs on the current stack, so skip its pins.
$PIP install -q --no-deps xanfis==1.1.0
"$VENV/bin/python" - <<'PY'
import importlib
for name in ("torchanfis", "xanfis", "anfis_toolbox", "sanfis"):
    try:
        importlib.import_module(name)
        print(f"{name}: ok")
    except Exception as exc:  # report, do not fail the whole setup
        print(f"{name}: import failed: {exc!r}")
PY
echo "peer environment ready: $VENV"
