# @package _global_
# A twin of the SpectraQuest Gearbox Fault Diagnostics Simulator recording in ../shared/data
# (NREL/OpenEI 623): the contact model at the rig's geometry, speed, rate, loads and channels,
# seen through a housing path with the background a real gearbox has (docs/twin.md).
# Usage: gearnet simulate data=spectraquest_twin, or a calibrated twin:
# gearnet twin calibrate ../shared/data/spectraquest-gfd/h30hz*.csv.gz --shaft-hz 30 --out twin.yaml
# then gearnet simulate --config twin.yaml (this file's values where the calibration is silent).
#
# What is MEASURED from the recording's spectra (gearnet twin calibrate reproduces each):
#   - shaft period 430.2 samples at 0-10 % load (432.3 at 90 %); dominant mesh order 32.000 on it;
#   - a 5-revolution repeat of the signal (the hunting period of 32 and 80 teeth);
# What is INFERRED from those figures (stated as inferred wherever shown):
#   - 32 teeth on the 30 Hz shaft (the file names' speed), the broken tooth on it (the sidebands
#     of the broken recordings sit about order 32);
#   - the mate has 80 teeth (5-revolution repeat and its shaft line at order 0.4);
#   - the sampling rate 430.2 x 30 Hz = 12 906 Hz (the publisher states none);
# What is ASSUMED (the publisher gives no figure; change it when the rig's data sheet is known):
#   - module 1.5 mm and face width 12.7 mm (a bench gearbox of this size), steel discs;
#   - the brake's range: 0-90 % load = 0.5-9.5 N m on the 32-tooth shaft (0 % = bearing drag);
#   - the broken tooth: half its height lost from the tip (loss_fraction 0.5).
# Written out in full, not over data=simulated: its six classes cannot be removed by a merge.
defaults:
  - _self_

data:
  kind: simulated
  name: spectraquest_twin
  path: ${paths.data_dir}/simulated/${data.name}.h5
  classes:
    healthy: {}
    broken: {loss_fraction: 0.5, loss_mode: height}
  # 2048-sample windows (the rig study's window) at the inferred rate
  fs_hz: 12906.0
  segment_s: 0.15868588
  run_s: 1.2694871         # 8 windows per run
  segments_per_class: 640  # 80 runs per class, 20 per gear (units_per_class: 4)
  oversample: null         # internal rate from the model's highest mode (>= 102.4 kHz)
  speed_rpm: 1800.0        # 30 Hz on the 32-tooth shaft (file names; inferred)
  speed_jitter: 0.005      # the rig's speed falls 0.5 % from 0 to 90 % load (432.3 / 430.2)
  load_nm: 5.0             # the torque range 0.5-9.5 N m (assumed), uniform per run
  load_jitter: 0.9
  noise_snr_db: 60.0       # IEPE sensor and analyser floor, ~60 dB below the signal (CONTACT_FACTS §6)
  noise_rms_m_per_s2: null
  noise_reference_runs: 4
  iso_grade: 6             # ISO 1328 grade-6 gears, each unit its own deviations
  units_per_class: 4
  settle_time_constants: 7.0
  n_jobs: 2
  batch_runs: 64
  protocol: unit
  test_fraction: 0.2
  val_fraction: 0.1
  generate_if_missing: true
  sensors:
    names: [a1, a2, a3, a4]   # four accelerometers "in four directions" (the recording's README)
    keep_pinion: true
    path: null                 # drawn from ranges below; a calibration gives the rig's own
    ranges:
      n_modes: 8
      freq_hz: [500.0, 5000.0]   # the rig's healthy power lies at 0.5-4.8 kHz (80 % of a1's)
      damping: [0.01, 0.05]
      modal_mass_kg: [1.0, 10.0]
      sensor_freq_hz: [20000.0, 30000.0]
      sensor_damping: [0.01, 0.03]
    remount: {freq: 0.02, damping: 0.2, gain_db: 4.0}
    background:
      relative: true
      # the rig's healthy a1: mesh harmonics 10-19 % of the power (healthy_stats); the rest is
      # broadband, its residual kurtosis 4-6.8: impacts
      broadband_rms: [2.5, 2.5, 2.5, 2.5]
      impact_rate_hz: 300.0
      jitter_db: 2.0
      lines:  # unbalance 1x and misalignment 2x of both shafts, 5 % / 3 % of the gear signal
        - {shaft: pinion, order: 1, rms: [0.05, 0.05, 0.05, 0.05]}
        - {shaft: pinion, order: 2, rms: [0.03, 0.03, 0.03, 0.03]}
        - {shaft: gear, order: 1, rms: [0.05, 0.05, 0.05, 0.05]}
        - {shaft: gear, order: 2, rms: [0.03, 0.03, 0.03, 0.03]}
    gain: null
    units: m/s^2

# The Fisher ranking's candidates: the rig's own four channels.  The pinion channel stays in the store
# for comparison (docs/twin.md), but the real rig has no such sensor: a detector that read it could not
# predict the real files (features.channels=null ranks it too).
features:
  channels: [a1, a2, a3, a4]

physics:
  gear:
    teeth_pinion: 32
    teeth_gear: 80
    module_m: 1.5e-3
    face_width_m: 0.0127
  # solid steel discs of the gears' pitch radius and face width (docs/twin.md)
  mass_pinion_kg: null
  mass_gear_kg: null
  inertia_pinion_kg_m2: null
  inertia_gear_kg_m2: null
  stiffness_points_per_rev: 12800   # 400 per mesh period, as the 19/48 default
  # ISO/TR 10064-2 minimum (2/3)(0.06 + 0.0005 a + 0.03 m) mm at a = 84 mm, m = 1.5 mm
  backlash_um: 98.0
  # The 32/80 pair's own rating (gearnet.physics.mesh.rating.rate_pair, contact-limited) and the tip
  # relief designed for it by the rule of gearnet.physics.contact.relief (delta_1 at the design load,
  # 9.60 µm, + f_pe of the grade-6 gear, 7.13 µm; long relief (eps - 1) / eps), as the default pair's
  # (tests/test_relief.py checks both); the drive is the rig's small motor.
  design_load_nm: 78.9
  tip_relief_kind: linear
  tip_relief_um: 16.74
  tip_relief_length: 0.4275
  drive_torque_limit_nm: 50.0
