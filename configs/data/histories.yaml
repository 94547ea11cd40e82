# Degradation histories (issue 30; docs/monitoring.md, docs/physics.md "Degradation histories"):
# data.units physical gear sets (grade-6 deviations each), inspected every inspection_h hours of
# operation under a load and speed profile with per-inspection jitter; each healthy until its
# fault initiates, then growing by its damage law until failure (crack -> broken tooth, spall,
# wear), a share never failing.  Every inspection is one recording of the default generator's
# physics (contact mesh, drive, deviations, noise at one absolute level).  `gearnet simulate
# data=histories`; python train.py task=monitor data=histories.  All values SI, times in hours.
kind: histories
name: histories
path: ${paths.data_dir}/histories/${data.name}-${gearnet_settings_tag:}.h5
units: 24
# fault modes of the failing units, in turn; censored_fraction of the units never initiates
modes: [crack, pitting, wear]
censored_fraction: 0.25
# Hours of operation between inspections, and the end of observation.  At half the design load a
# crack grows from 1 mm to its critical 3.08 mm in about 1.1 h (0.87-1.37 h over the +-10 % load
# jitter), a spall to 4 % of the flank in about 1.6 h, wear through the case in about 1.2 h: 0.1 h
# gives 9-16 inspections of a growing fault (docs/physics.md "Degradation histories").
inspection_h: 0.1
horizon_h: 4.5
# Recorded length of one inspection (s): 50 pinion revolutions at 1200 rpm (49 at -2 % speed), at
# least one hunting-tooth period of the 19/48 pair (48 pinion revolutions, in which every pinion
# tooth meets every gear tooth once): the monitor's TSA averages whole periods, so the mating
# gear's own deviations average out of the pinion's TSA instead of changing with the gear's
# alignment from one recording to the next (docs/monitoring.md, "Why an inspection spans the
# hunting-tooth period").
inspection_s: 2.5
# No initiation before min_h (the baseline period: 10 inspections); then Weibull(shape, scale_h)
# hours later.
initiation:
  min_h: 1.0
  weibull_shape: 2.0
  weibull_scale_h: 1.5
# Damage laws (gearnet/physics/life/growth.py; sources in docs/physics.md): {} = the defaults.
life:
  crack: {}
  spall: {}
  wear: {}
# The operating profile: half the pair's design load (139.2 N m), 1200 rpm, uniform jitter per
# inspection interval.  Inspections are taken at one speed set point (+-0.5 %), as monitoring
# acquires at a standard operating condition: with the default dataset's +-2 % some inspections
# fall outside the speed range of their unit's baseline, where a healthy unit's TSA change reads
# up to 9.2 against at most 1.7 inside it (unit 8; docs/monitoring.md).
# The load varies +-10 % and the baseline is conditioned on it.
speed_rpm: 1200.0
load_nm: 69.6
speed_jitter: 0.005
load_jitter: 0.1
fs_hz: 25600
oversample: 4
iso_grade: 6
profile_systematic_share: 0.75
noise_snr_db: 20.0
noise_rms_m_per_s2: null
noise_reference_runs: 4
settle_time_constants: 7.0
n_jobs: 2
batch_runs: 64
# Evaluation by unit: whole units to the test side (stratified by mode), never seen in training.
protocol: unit
test_fraction: 0.5
val_fraction: 0.1
generate_if_missing: true
