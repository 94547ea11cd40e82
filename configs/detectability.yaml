# Fault-size detectability study (`gearnet detectability`, docs/features.md "Detectability study").
# For every fault a severity grid, crossed with SNR levels and feature sets: healthy vs that fault
# at that size, accuracy as mean +- t-based 95 % CI over repeated grouped splits (by unit under
# data.protocol=unit, the default: test gears never seen in training; by run otherwise).
# Plus six-class diagnosis at one SNR with two feature sets on the same splits.
# Overrides on the command line: `gearnet detectability study.repeats=3 data.segments_per_class=20`.
defaults:
  - data: simulated
  - physics: default
  - paths: default
  - cluster: default
  - _self_

seed: 42
# No Hydra run here (the command composes the config itself): outputs go to study.out_dir.
paths:
  output_dir: ${study.out_dir}

# Simulated data of every cell (the rest of configs/data/simulated.yaml applies): the paper's
# 0.1 s segments (2 pinion revolutions at 1200 rpm: the TSA averages 1 or 2 under +-2 % speed),
# runs of 0.5 s (5 segments: 8 runs per class), +-10 % load and +-2 % speed between runs so
# classes have spread.  A TSA is made for longer windows: data.segment_s=0.5 data.run_s=1.0
# (10 revolutions per segment, 20 runs per class; `make results` runs both).
data:
  name: detectability
  segments_per_class: 40
  segment_s: 0.1
  run_s: 0.5
  load_jitter: 0.1
  speed_jitter: 0.02
  noise_snr_db: null   # noise is added by the study at each study.snr_db level
  n_jobs: 1

study:
  # Output folder; a timestamped subfolder is created unless study.overwrite_dir=true.
  out_dir: ${paths.log_dir}/detectability
  # SNR levels in dB; null = noise-free (infinite SNR).  White noise of one absolute level for both
  # classes, sigma^2 = P_healthy / 10^(SNR/10) (as the generator's dataset-level data.noise_snr_db).
  snr_db: [null, 30, 20, 10]
  # Load axis (N m of pinion torque): null = data.load_nm only; a list runs the whole study at each
  # load into <out>/load_<T>nm/ and writes min_severity_by_load.md (gearnet.studies.detectability_loads).
  # `make results` runs [11, 69.6, 139.2]: the paper's rig load, half and all of the design load.
  loads_nm: null
  feature_sets: [paper, gear]
  # TSA angle reference: true = the simulated tachometer (each revolution between its pulses, as a
  # rig's encoder gives it); false = the stored speed (the realised mean speed of each segment).
  tacho: true
  # Fisher top-k of each set (fitted on the training split of each repeat), then the classifier.
  k: 3
  classifier:
    _target_: sklearn.ensemble.RandomForestClassifier
    n_estimators: 60
    max_depth: 8
    n_jobs: 1
    random_state: ${seed}
  # Repeated grouped splits: StratifiedGroupKFold(n_folds, shuffle) by run, first fold as test,
  # one shuffle seed per repeat (the same splits for every SNR and feature set of a cell).
  repeats: 8
  n_folds: 4
  # A severity counts as detected when the mean accuracy reaches this.
  detect_threshold: 0.9
  # Severity grids: make_fault(<fault>, <param>=value, **fixed).  `param` is plotted on the x axis
  # (values in SI units; lengths shown in mm).  broken.loss_fraction (1.0 = missing tooth) needs the
  # partial-breakage physics; without it only loss_fraction = 1.0 (the missing tooth) is run.
  faults:
    crack:   {param: depth_m, values: [0.5e-3, 1.17e-3, 2.34e-3, 3.5e-3], fixed: {}}
    chipped: {param: height_m, values: [1.0e-3, 2.0e-3, 3.0e-3, 4.0e-3], fixed: {width_m: 8.0e-3}}
    pitting: {param: count, values: [1, 2, 4, 8], fixed: {}}
    wear:    {param: depth_m, values: [0.01e-3, 0.02e-3, 0.05e-3, 0.2e-3], fixed: {distribution: archard}}
    # broken from the root over a share of the face width (the default class: 0.25); 1.0 is the
    # paper's missing tooth (docs/physics.md, "Partial breakage")
    broken:  {param: loss_fraction, values: [0.1, 0.25, 0.5, 1.0], fixed: {loss_mode: width}}
  # Six-class diagnosis (data.classes of configs/data/simulated.yaml) at one SNR, two sets.
  diagnosis:
    enabled: true
    snr_db: 20
    feature_sets: [paper, all]
    k: 6
    segments_per_class: 40
  # study.feature_sets (and study.diagnosis.feature_sets) may also name cnn_anfis: the learned set,
  # model=cnn_anfis trained on each split's raw training windows (docs/deep.md), with these
  # settings; about 3 s per fit on one core here, i.e. ~35 min more for the default grid.
  learned:
    epochs: 60
    batch_size: 16
    lr: 3.0e-3
    n_features: 4
  # Angle-domain settings of the gear metrics (as features.gear of train.py).
  gear:
    teeth: 19
    samples_per_rev: 2048
    min_revolutions: 1
    shaft_harmonics: 2
    sidebands: 1
    envelope_half_band: null
  progress: true
