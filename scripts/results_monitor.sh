#!/usr/bin/env bash
# docs/results.md's block 8: monitoring each unit against its own baseline, beside the population
# classifier, on the default history set (data=histories: 24 grade-6 units, crack / spall / wear
# and censored, 69.6 N m +- 10 %, 1200 rpm +- 0.5 %, 20 dB, inspections of 2.5 s every 0.1 h;
# test units never seen in training).  Writes OUT_DIR/monitor/: the store's simulation speed
# (inspections per CPU second), the run folder (metrics.json, trends.png, rul.png) and monitor.md,
# the pasted table.  About 10 min on 2 cores:
#   bash scripts/results_monitor.sh [OUT_DIR]
# then: python scripts/readme_results.py OUT_DIR docs/results.md README.md --only monitor
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=${1:-logs/results}
BIN=${BIN:-.venv/bin}
mkdir -p "$OUT/monitor" "$OUT/_data"
STORE="$OUT/_data/histories.h5"
t0=$SECONDS
"$BIN/gearnet" simulate data=histories --out "$STORE" --overwrite --no-progress 2> "$OUT/monitor/simulate.log"
speed=$(grep -o "[0-9.e+]* inspections per CPU second" "$OUT/monitor/simulate.log" | head -1)
echo "== histories simulated: $((SECONDS - t0)) s ($speed)"
t0=$SECONDS
rm -rf "$OUT/monitor/run"
"$PY" train.py task=monitor data=histories "data.path=$STORE" hydra.run.dir="$OUT/monitor/run" \
  > "$OUT/monitor/train.log" 2>&1
echo "== monitor: $((SECONDS - t0)) s"
{ cat "$OUT/monitor/run/monitor.md"; echo; echo "Simulation speed: $speed (\`gearnet simulate data=histories\`, 2 workers)."; } \
  > "$OUT/monitor/monitor.md"
cat "$OUT/monitor/monitor.md"
