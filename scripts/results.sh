#!/usr/bin/env bash
# Reproduce docs/results.md (the README's results summary and its blocks): each block is one Hydra sweep and one `gearnet report`
# (logs/results/<block>/report.md: mean ± 95 % CI over the outer repeats in every cell, and the
# paired ANFIS-minus-baseline differences with ties).
# Usage: make results  (or: bash scripts/results.sh [OUT_DIR]).
# Budget: about 45 min on 2 cores (the signal models add about 20 min); blocks run in two lanes (one core each) and each prints the
# time it took.  Set LANES=1 to run them one after another.
set -euo pipefail
cd "$(dirname "$0")/.."

# --- switches for the lead --------------------------------------------------------------------
# Data config of the paper-comparison blocks: the paper's noise-free, jitter-free linear-mesh setup.
PAPER_DATA=${PAPER_DATA:-simulated_ideal}
# The paper's selection (its plain Fisher top k, no redundancy guard: docs/features.md) for every
# paper-comparison block, whatever PAPER_DATA sets; the default-data blocks keep the guard.
PAPER_SELECTION=(features.redundancy=none)
# Outer repeats (grouped splits, seeds 42..42+R-1) of every run.
REPEATS=${REPEATS:-5}
LANES=${LANES:-2}
K_VALUES=${K_VALUES:-1,2,4}          # feature counts of block 3 (k = 3 is block 1)
SQ_WINDOWS=${SQ_WINDOWS:-1024,2048}  # SpectraQuest window lengths (samples)
# SpectraQuest scalings: the default quantile map clips beyond the training range, which costs
# the untuned SVM 0.15 when testing on loads above the training loads; robust scaling does not
# clip (docs/evaluation.md, "Scaling").
SQ_SCALINGS=${SQ_SCALINGS:-quantile,robust}
# The signal models (docs/deep.md: cnn_anfis = WDCNN trunk -> learned features -> ANFIS, cnn = WDCNN)
# on the same stores and splits as the blocks they join.  SIGNAL_TUNE=true tunes them too (their
# 4-candidate grids x 3 inner folds: 13 trainings per repeat instead of 1, about 5 h more on this
# machine for the default dataset); false trains them at their documented defaults.
SIGNAL_TUNE=${SIGNAL_TUNE:-false}
# The cnn_anfis ablation (model.input raw/angle/residual x hybrid learning on/off, six-class
# diagnosis on the default dataset, about 30 min on one core); false skips it.
SIGNAL_ABLATION=${SIGNAL_ABLATION:-false}
# A cnn_anfis column in the detectability study (block 5): cnn_anfis trained on the raw windows of
# every cell's splits (640 fits of about 5 s of one core each, plus the diagnosis: about 55 min
# more in lane 2); false leaves the study as it is.
DETECT_SIGNAL=${DETECT_SIGNAL:-false}
# The load axis of the 0.1 s detectability studies (N m of pinion torque): the paper's rig load,
# half and all of the pair's 139.2 N m design load (configs/physics/default.yaml).
DETECT_LOADS=${DETECT_LOADS:-[11,69.6,139.2]}
# A Dask cluster (cluster.address: tcp://host:port, or local:N, docs/cluster.md; results equal to one
# machine's): every block (each train.py sweep, each block script) runs as a task on it, and the
# detectability studies send their cells to it; empty: everything runs here.
CLUSTER=${CLUSTER:-}
detect_sets=()
if [ "$DETECT_SIGNAL" = true ]; then
  detect_sets=("study.feature_sets=[paper,gear,cnn_anfis]" "study.diagnosis.feature_sets=[paper,all,cnn_anfis]")
fi
# ----------------------------------------------------------------------------------------------

PY=${PY:-.venv/bin/python}
OUT=${1:-logs/results}
SQ_ROOT=${SQ_ROOT:-../shared/data/spectraquest-gfd}
PHM_ROOT=${PHM_ROOT:-../shared/data/phm2009-gearbox}
# Outer repeats of the PHM 2009 block: 3, one per held-out input speed (about 40 min on one core)
PHM_REPEATS=${PHM_REPEATS:-3}
mkdir -p "$OUT"
PAPER_STORE="$OUT/_data/paper.h5"      # data=$PAPER_DATA
DEFAULT_STORE="$OUT/_data/default.h5"  # data=simulated
export OMP_NUM_THREADS=1
common=(trainer.enable_progress_bar=false "evaluation.repeats=$REPEATS" "~logger")

# A block's command here or, with CLUSTER set, as a task on that Dask cluster (scripts/cluster_task.py:
# the command unchanged, run on a worker in this checkout, which the workers must see at the same path)
on_cluster() {
  if [ -n "$CLUSTER" ]; then "$PY" scripts/cluster_task.py "$CLUSTER" -- "$@"; else "$@"; fi
}

sweep() {  # name, overrides...
  local name=$1; shift
  local t0=$SECONDS
  rm -rf "${OUT:?}/$name"
  if ! on_cluster "$PY" train.py -m "$@" "${common[@]}" hydra.sweep.dir="$OUT/$name" > "$OUT/$name.log" 2>&1; then
    echo "== $name FAILED after $((SECONDS - t0)) s: see $OUT/$name.log"; return 1
  fi
  "$PY" -m gearnet.cli report "$OUT/$name" > /dev/null
  echo "== $name: $((SECONDS - t0)) s -> $OUT/$name/report.md"
}

sweep_into() {  # block, sub-folder, overrides...: a second sweep inside a block, then the block's report again
  local name=$1 sub=$2; shift 2
  local t0=$SECONDS
  rm -rf "${OUT:?}/$name/$sub"
  if ! on_cluster "$PY" train.py -m "$@" "${common[@]}" hydra.sweep.dir="$OUT/$name/$sub" > "$OUT/$name.$sub.log" \
      2>&1; then
    echo "== $name/$sub FAILED after $((SECONDS - t0)) s: see $OUT/$name.$sub.log"; return 1
  fi
  "$PY" -m gearnet.cli report "$OUT/$name" > /dev/null
  echo "== $name/$sub: $((SECONDS - t0)) s -> $OUT/$name/report.md"
}

lane1() {
  # 1. The paper's setup, every model tuned on its training split (inner grouped CV).
  sweep paper "data=$PAPER_DATA" "data.path=$PAPER_STORE" "${PAPER_SELECTION[@]}" task=detection,diagnosis model=anfis,svm,knn,rf model.tune=true
  # 2. The default dataset: one-way contact physics turned by a speed-controlled drive at half the
  #    design load, a quarter of the face broken from the root, run-to-run variability (speed, load, start angle, eccentricity) and 20 dB
  #    measurement noise, tuned; the paper's 13 and the 13 + 8 TSA gear metrics (tachometer TSA).
  #    Under protocol unit the test gear sets are never seen in training; under run, one gear set
  #    per class is split by run (the paper's rig): side by side for every model.
  sweep default data=simulated "data.path=$DEFAULT_STORE" task=detection,diagnosis model=anfis,svm,knn,rf model.tune=true \
    features.set=paper,all data.protocol=unit,run
  # 2b. The signal models on the same store and splits (their cells join the table above, paired
  #     against ANFIS and the tuned baselines, and cnn_anfis against every other model).
  sweep_into default signal data=simulated "data.path=$DEFAULT_STORE" task=detection,diagnosis model=cnn_anfis,cnn \
    "model.tune=$SIGNAL_TUNE" data.protocol=unit,run
  if [ "$SIGNAL_ABLATION" = true ]; then
    sweep signal_ablation data=simulated "data.path=$DEFAULT_STORE" task=diagnosis model=cnn_anfis \
      model.input=raw,angle,residual model.hybrid=false,true
  fi
  # 3. Feature count, diagnosis, tuned (k = 3 is block 1).
  sweep features_k "data=$PAPER_DATA" "data.path=$PAPER_STORE" "${PAPER_SELECTION[@]}" task=diagnosis model=anfis,svm,knn,rf model.tune=true \
    "features.k=$K_VALUES"
  # 5c. The 10-revolution and the 0.1 s studies on perfect gears (data.iso_grade=null: no pitch,
  #     profile or runout deviation): how much real gears hide the mild faults (beside 5 and 5b);
  #     the 0.1 s one at the three loads, as 5.
  study detectability_perfect data.iso_grade=null data.segment_s=0.5 data.run_s=1.0
  study detectability_perfect_2rev data.iso_grade=null "study.loads_nm=$DETECT_LOADS"
  # 8. A gear's life: each unit of the default history set against its own baseline, beside the
  #    population classifier (scripts/results_monitor.sh, about 10 min).
  on_cluster env PY="$PY" bash scripts/results_monitor.sh "$OUT"
}

lane2() {
  # 1b. Every model at its default hyperparameters (ANFIS = the paper's 2-MF, 8-rule setup), with
  #     plain z-scoring and with the default quantile scaling: the effect of tuning and of scaling.
  sweep paper_untuned "data=$PAPER_DATA" "data.path=$PAPER_STORE" "${PAPER_SELECTION[@]}" task=detection,diagnosis model=anfis,svm,knn,rf \
    features.scaling=standard,quantile
  # 4. The SpectraQuest test-bench recording (healthy vs broken tooth), channel a1, tuned.
  if [ -d "$SQ_ROOT" ]; then
    # (the plain Fisher top k, as the table was measured before the redundancy guard of issue 35)
    sweep spectraquest task=detection data=spectraquest data.root="$SQ_ROOT" "${PAPER_SELECTION[@]}" \
      "data.window_samples=$SQ_WINDOWS" 'data.channels=[a1]' \
      data.protocol=stratified,leave_loads_out,train_low_test_high 'data.test_loads=[20,60]' \
      data.load_threshold=50 "features.scaling=$SQ_SCALINGS" model=anfis,svm,knn,rf model.tune=true
    # 4b. The signal models on the same windows and protocols (scaling does not apply to them).
    sweep_into spectraquest signal task=detection data=spectraquest data.root="$SQ_ROOT" \
      "data.window_samples=$SQ_WINDOWS" 'data.channels=[a1]' \
      data.protocol=stratified,leave_loads_out,train_low_test_high 'data.test_loads=[20,60]' \
      data.load_threshold=50 model=cnn_anfis,cnn "model.tune=$SIGNAL_TUNE"
  else
    echo "skipping the SpectraQuest sweep: $SQ_ROOT not found (set SQ_ROOT=...)"
  fi
  # 5. Fault-size detectability (tachometer-TSA gear metrics vs the paper's 13) and six-class
  #    diagnosis at 20 dB, paper vs all, on the same splits (configs/detectability.yaml): the
  #    paper's 0.1 s segments (2 revolutions), then 0.5 s (10 revolutions, what a TSA is made for).
  #    The 0.1 s study at three loads (study.loads_nm): the paper's rig load, half the design load
  #    (the default) and the design load; the 0.5 s one at the default load.
  study detectability "study.loads_nm=$DETECT_LOADS" ${detect_sets[@]+"${detect_sets[@]}"}
  study detectability_10rev data.segment_s=0.5 data.run_s=1.0
  # 6. Sim-to-real: a twin calibrated from the recording's healthy files, detectors trained on it
  #    alone tested on every real load (scripts/results_transfer.sh).
  on_cluster env PY="$PY" bash scripts/results_transfer.sh "$OUT"
  # 7. The PHM 2009 gearbox (skipped where ../shared/data/phm2009-gearbox is absent): every
  #    indicator model x paper/gear/all, detection and diagnosis, unseen speeds and loads, and
  #    spur 2 vs spur 3 (the chipped 32T) (scripts/results_phm2009.sh).
  if [ -d "$PHM_ROOT" ]; then
    on_cluster env PY="$PY" REPEATS="$PHM_REPEATS" PHM_ROOT="$PHM_ROOT" bash scripts/results_phm2009.sh "$OUT"
  else
    echo "skipping the PHM 2009 sweep: $PHM_ROOT not found (set PHM_ROOT=...)"
  fi
}

study() {  # name, overrides of configs/detectability.yaml...
  local name=$1; shift
  local t0=$SECONDS
  rm -rf "${OUT:?}/$name"
  local where=()
  if [ -n "$CLUSTER" ]; then where=("cluster.address=$CLUSTER"); fi
  if ! "$PY" -m gearnet.cli detectability --no-progress --out "$OUT/$name" "$@" ${where[@]+"${where[@]}"} \
      > "$OUT/$name.log" 2>&1; then
    echo "== $name FAILED after $((SECONDS - t0)) s: see $OUT/$name.log"; return 1
  fi
  echo "== $name: $((SECONDS - t0)) s -> $OUT/$name/"
}

t_all=$SECONDS
# the two simulated datasets, generated afresh on the current physics, once, before the lanes
# (both would otherwise try to generate them)
rm -rf "${OUT:?}/_data"
"$PY" train.py "data=$PAPER_DATA" "data.path=$PAPER_STORE" "${PAPER_SELECTION[@]}" "${common[@]}" model=knn evaluation.repeats=1 \
  hydra.run.dir="$OUT/_dataset_check" > "$OUT/_dataset_check.log" 2>&1
"$PY" train.py data=simulated "data.path=$DEFAULT_STORE" "${common[@]}" model=knn evaluation.repeats=1 \
  hydra.run.dir="$OUT/_dataset_check_default" > "$OUT/_dataset_check_default.log" 2>&1
if [ "$LANES" -ge 2 ]; then
  lane1 & pid1=$!
  lane2 & pid2=$!
  status=0
  wait "$pid1" || status=1
  wait "$pid2" || status=1
else
  lane1; lane2; status=0
fi
echo "== all blocks: $((SECONDS - t_all)) s"
exit $status
