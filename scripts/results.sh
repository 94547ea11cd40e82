#!/usr/bin/env bash
# Reproduce the README's results section: each block is one Hydra sweep and one `gearnet report`.
# Usage: make results  (or: bash scripts/results.sh [OUT_DIR]); takes ~15-25 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=${1:-logs/results}
SQ_ROOT=${SQ_ROOT:-../shared/data/spectraquest-gfd}
mkdir -p "$OUT"
common=(trainer.enable_progress_bar=false)

sweep() {  # name, overrides...
  local name=$1; shift
  rm -rf "$OUT/$name"
  "$PY" train.py -m "$@" "${common[@]}" hydra.sweep.dir="$OUT/$name" > "$OUT/$name.log" 2>&1
  "$PY" -m gearnet.cli report "$OUT/$name" > /dev/null
  echo "== $name: $OUT/$name/report.md"
}

# 1. The paper's setups on the default (noise-free) simulated dataset, ANFIS vs baselines.
sweep simulated task=detection,diagnosis model=anfis,svm,knn,rf
# 2. Feature-count sweep (paper: k = 3).
sweep simulated_k task=diagnosis model=anfis,svm,knn,rf features.k=1,2,3,4,5,6
# 3a. ANFIS premises moved by Adam (lr 0.1) instead of MATLAB's step-size rule (initial step 0.01).
sweep simulated_adam task=detection,diagnosis model=anfis model.step_rule=adam model.lr=0.1
# 3b. ANFIS with a clustered rule base (one rule per k-means cluster) instead of the 2-MF grid.
sweep simulated_cluster task=detection,diagnosis model=anfis model.rules=cluster model.n_rules=12
# 4. Beyond the paper: measurement noise (20 dB SNR) and +-10 % load variation between runs.
sweep simulated_noisy data=simulated_noisy task=detection,diagnosis model=anfis,svm,knn,rf
# 5. The SpectraQuest test-bench recording (healthy vs broken tooth): windows x channels x protocols.
if [ -d "$SQ_ROOT" ]; then
  sweep spectraquest task=detection data=spectraquest data.root="$SQ_ROOT" \
    data.window_samples=256,512,1024,2048 'data.channels=[a1],[a1,a2,a3,a4]' \
    data.protocol=stratified,leave_loads_out,train_low_test_high 'data.test_loads=[20,60]' \
    data.load_threshold=50 model=anfis,svm,knn,rf
else
  echo "skipping the SpectraQuest sweep: $SQ_ROOT not found (set SQ_ROOT=...)"
fi
