# @package _global_
# The default dataset (the paper's 19/48 pair, data=simulated) seen as a test rig's housing
# accelerometers see it: two housing channels h1, h2 through a transmission path drawn for this
# installation, with background vibration (docs/twin.md); the pinion's acceleration stays
# channel 0.  The levels are the uncalibrated guess of data=spectraquest_twin (a calibration
# from healthy recordings replaces them: gearnet twin calibrate).
# Usage: gearnet simulate data=simulated_sensors, python train.py data=simulated_sensors
defaults:
  - /data/simulated@data
  - _self_

data:
  name: sensors
  sensors:
    names: [h1, h2]
    keep_pinion: true
    path: null
    ranges:
      n_modes: 8
      freq_hz: [500.0, 10000.0]      # the output band fs/2.56 of 25.6 kHz
      damping: [0.01, 0.05]
      modal_mass_kg: [1.0, 10.0]
      sensor_freq_hz: [20000.0, 30000.0]
      sensor_damping: [0.01, 0.03]
    remount: {freq: 0.02, damping: 0.2, gain_db: 1.0}
    background:
      relative: true
      broadband_rms: [2.5, 2.5]
      impact_rate_hz: 300.0
      jitter_db: 1.0
      lines:  # unbalance 1x and misalignment 2x of both shafts
        - {shaft: pinion, order: 1, rms: [0.05, 0.05]}
        - {shaft: pinion, order: 2, rms: [0.03, 0.03]}
        - {shaft: gear, order: 1, rms: [0.05, 0.05]}
        - {shaft: gear, order: 2, rms: [0.03, 0.03]}
    gain: null
    units: m/s^2
