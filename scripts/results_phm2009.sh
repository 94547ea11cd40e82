#!/usr/bin/env bash
# docs/results.md's PHM 2009 gearbox block (§7): every indicator model x feature set (paper, gear,
# all: the gear metrics per shaft, input / idler / output, from the tachometer), detection and
# diagnosis, trained on two input speeds and tested on the third (leave_speeds_out, each speed
# held out in turn: one row per test speed) and trained on one load and tested on the other
# (leave_load_out); then spur 2 against spur 3 (the chipped 32T, both with the eccentric 48T)
# under leave_speeds_out.  Untuned (documented defaults), 16-input-revolution windows, both
# accelerometers, features.k=3.  Called by scripts/results.sh (lane 2); alone:
#   bash scripts/results_phm2009.sh [OUT_DIR]     (writes OUT_DIR/phm2009*/; REPEATS=3: ~40 min on 1 core)
# The signal models (cnn_anfis, WDCNN) on unseen speeds too (PHM_SIGNAL=false leaves them out, about 10 min).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=${1:-logs/results}
PHM_ROOT=${PHM_ROOT:-../shared/data/phm2009-gearbox}
REPEATS=${REPEATS:-5}
PHM_MODELS=${PHM_MODELS:-anfis,svm,knn,rf}
PHM_SIGNAL=${PHM_SIGNAL:-true}
export OMP_NUM_THREADS=1
if [ ! -d "$PHM_ROOT" ]; then
  echo "skipping the PHM 2009 block: $PHM_ROOT not found (set PHM_ROOT=...)"; exit 0
fi
common=(trainer.enable_progress_bar=false "evaluation.repeats=$REPEATS" "~logger" data=phm2009
        "data.root=$PHM_ROOT")
run() {  # folder, overrides...
  local dir=$1; shift
  local t0=$SECONDS
  rm -rf "${OUT:?}/$dir"
  if ! "$PY" train.py -m "$@" "${common[@]}" hydra.sweep.dir="$OUT/$dir" > "$OUT/${dir//\//.}.log" 2>&1; then
    echo "== $dir FAILED after $((SECONDS - t0)) s: see $OUT/${dir//\//.}.log"; return 1
  fi
  echo "== $dir: $((SECONDS - t0)) s"
}
mkdir -p "$OUT"
run phm2009 task=detection,diagnosis features.set=paper,gear,all "model=$PHM_MODELS" \
  data.protocol=leave_speeds_out 'data.test_speeds_hz=[30],[40],[50]'
run phm2009/load task=detection,diagnosis features.set=paper,gear,all "model=$PHM_MODELS" \
  data.protocol=leave_load_out data.test_load=High,Low
if [ "$PHM_SIGNAL" = true ]; then
  run phm2009/signal task=detection,diagnosis model=cnn_anfis,cnn data.protocol=leave_speeds_out \
    'data.test_speeds_hz=[30],[40],[50]'
fi
"$PY" -m gearnet.cli report "$OUT/phm2009" > /dev/null
run phm2009_chip task=diagnosis 'data.cases=["spur 2","spur 3"]' features.set=paper,gear,all "model=$PHM_MODELS" \
  data.protocol=leave_speeds_out 'data.test_speeds_hz=[30],[40],[50]'
"$PY" -m gearnet.cli report "$OUT/phm2009_chip" > /dev/null
echo "== phm2009 blocks done"
