# Simulated dataset (default): the paper's 6 classes x 533 segments of 0.1 s from the 6-DOF gearbox
# model with one-way tooth contact (physics.mesh=contact), and the run-to-run variability a real
# rig has: speed and load jitter, random start angle (segments are not a whole number of
# revolutions), eccentricity per ISO 1328 grade 6, and measurement noise of one absolute level
# for the whole dataset.  data=simulated_ideal is the paper's noise-free, jitter-free setup.
# `gearnet simulate`, docs/physics.md.  All values SI.
kind: simulated
name: default
# Default store location (`gearnet simulate` writes here unless --out is given): the name and 8 hex
# digits of a hash of every setting that changes the signals (data.* but the split and file
# names, physics.*, seed), so `data.segments_per_class=20` gets its own file, e.g.
# datasets/simulated/default-1a2b3c4d.h5 (gearnet.config.settings_tag).
path: ${paths.data_dir}/simulated/${data.name}-${gearnet_settings_tag:}.h5
# Classes in label order: fault name -> severity overrides of gearnet.physics.make_fault
# ({} = the paper's Table 1 severities: crack 2.34 mm at 45 deg, chip 2.5 x 8 mm, one 1 mm pit,
# 0.2 mm wear).  wear: Archard's depth along the profile (sliding, zero at the pitch point), 0.2 mm
# at its deepest, instead of the paper's uniform thinning (docs/physics.md "Faults as geometry").
# broken: the bending-fatigue failure, a tooth broken off from the root over a quarter of its face
# width (4 mm of 16 mm, the whole height: a corner breakage; docs/physics.md "Partial breakage"):
# it changes the loaded geometry at every load.  Every default class changes the static TE at
# the default load (`gearnet twin probe static-te`, tests/test_relief.py); loss_fraction: 1.0 is
# the paper's missing tooth.
classes:
  healthy: {}
  broken: {loss_fraction: 0.25, loss_mode: width}
  crack: {}
  chipped: {}
  pitting: {}
  wear: {distribution: archard}
segments_per_class: 533
# Segment length (s): 0.1 s = 2 pinion revolutions at 1200 rpm (PHYSICS_FACTS section 6.3); a TSA
# wants >= 10 (0.5 s).
segment_s: 0.1
# Recorded length of one run (s) after the start-up transient; cut into floor(run_s/segment_s)
# contiguous segments.  Each run is one realisation (own phase, jitter, noise seed).
run_s: 1.3
# Output sampling rate (Hz); must be >= 2.56 x the highest natural frequency of the model.
fs_hz: 25600
# Internal rate = oversample x fs_hz; the acceleration is FIR low-passed and decimated to fs_hz.
oversample: 4
# Operating point: pinion (input) speed, held by the drive (physics.drive), and the torque M1 on
# the pinion shaft; the brake holds the load torque M2 = M1 R_b2 / R_b1.  69.6 N m is half the
# pair's design load (physics.design_load_nm = 139.2 N m): a gearbox in service runs at part load,
# below the rating it was designed and relieved for (docs/physics.md "Operating load").  The
# paper's rig load, 11 N m (8 % of the rating), is data=simulated_rig_load.
speed_rpm: 1200.0
load_nm: 69.6
# Uniform jitter between runs, as a fraction: speed x (1 + speed_jitter U(-1, 1)), same for load.
# Both act through the drive (the set speed of the speed-controlled motor, the brake's torque)
# and the nonlinear contact dynamics.  The stored per-segment speed_rpm is the realised mean
# pinion speed over the segment, and tacho_s its tachometer pulses.  (physics.mesh=linear snaps
# jittered speeds to a whole number of solver steps per revolution, <= 1e-4 relative, for its
# periodic solver.)
speed_jitter: 0.02
load_jitter: 0.1
# Manufacturing deviations of real gears, ISO 1328-1 accuracy grade (0 finest .. 12; null =
# perfect gears): per tooth of pinion and gear the single pitch, profile slope and profile form
# deviation, per gear its runout, drawn once per physical gear within the grade's tolerances
# (grade 6: f_pt 8.3/9.1 µm, f_fa 8.6/9.7 µm, f_Ha 7.1/8.0 µm, F_r 21/28 µm pinion/gear;
# docs/physics.md, gearnet/physics/mesh/deviations.py).  Replaces runout_iso_grade.
iso_grade: 6
# The former key (runout only), kept so that setting it names its replacement: non-null is an error.
runout_iso_grade: null
# Physical gear sets (units) per class, each with its own deviations, sharing the class's runs.
units_per_class: 4
# Additive white measurement noise: one absolute level (m/s^2) for the whole dataset, identical
# for every class, set from the RMS of the first noise_reference_runs healthy runs at this SNR (dB);
# null = off (as in the paper).  noise_rms_m_per_s2 sets the level directly instead.
noise_snr_db: 20.0
noise_rms_m_per_s2: null
noise_reference_runs: 4
# Discard settle_time_constants x the slowest decay time of the model before recording.
settle_time_constants: 7.0
# Worker processes (-1 = all cores) and the largest lock-step batch of runs.
n_jobs: 2
batch_runs: 64
# Evaluation: protocol unit tests on gears never seen in training (per class, whole units to the
# test side, about test_fraction of the segments); run = one gear per class split by run (the
# paper's rig); stratified = every gear, split by run.  The validation carve-out of the training
# split (ANFIS checkpoint selection) is grouped as the protocol groups.
protocol: unit
test_fraction: 0.2
val_fraction: 0.1
# Generate the dataset when data.path is missing (train.py); false: stop and print the command.
generate_if_missing: true
