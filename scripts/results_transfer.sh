#!/usr/bin/env bash
# docs/results.md's "Sim-to-real" block (§6): a twin calibrated from the SpectraQuest recording's HEALTHY
# files only, simulated, compared with the rig channel by channel, and detectors trained on the
# twin alone tested on every load of the recording (beside the same chain trained on the
# recording's other loads).  Called by scripts/results.sh (lane 2); alone:
#   bash scripts/results_transfer.sh [OUT_DIR]      (writes OUT_DIR/transfer/..., ~20 min on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
OUT=${1:-logs/results}/transfer
SQ_ROOT=${SQ_ROOT:-../shared/data/spectraquest-gfd}
TRANSFER_SETS=${TRANSFER_SETS:-paper,gear,all}
export OMP_NUM_THREADS=1
if [ ! -d "$SQ_ROOT" ]; then
  echo "skipping the sim-to-real block: $SQ_ROOT not found (set SQ_ROOT=...)"; exit 0
fi
t0=$SECONDS
rm -rf "${OUT:?}"
mkdir -p "$OUT"
"$PY" -m gearnet.cli twin calibrate "$SQ_ROOT"/h30hz*.csv.gz --shaft-hz 30 --out "$OUT/twin.yaml" \
  > "$OUT/calibrate.log" 2>&1
"$PY" -m gearnet.cli simulate --config "$OUT/twin.yaml" --out "$OUT/twin.h5" --no-progress \
  > "$OUT/simulate.log" 2>&1
"$PY" -m gearnet.cli twin compare --twin "$OUT/twin.h5" --sq-root "$SQ_ROOT" > "$OUT/twin_vs_rig.md" 2> "$OUT/compare.log"
for set in ${TRANSFER_SETS//,/ }; do
  "$PY" -m gearnet.cli transfer --sim "$OUT/twin.h5" --real "$SQ_ROOT" --out "$OUT/$set" --features "$set" \
    > "$OUT/transfer_$set.log" 2>&1
  # the same, every feature referred to each side's healthy baseline (docs/twin.md)
  "$PY" -m gearnet.cli transfer --sim "$OUT/twin.h5" --real "$SQ_ROOT" --out "$OUT/${set}_baseline" \
    --features "$set" --baseline healthy > "$OUT/transfer_${set}_baseline.log" 2>&1
done
echo "== transfer: $((SECONDS - t0)) s -> $OUT/"
