# The PHM Society 2009 Data Challenge gearbox (gearnet.io.phm2009): two stages (spur: input 32T ->
# idler 96T, idler 48T -> output 80T), two accelerometers (input, output), a 10 pulse-per-revolution
# tachometer on the input shaft, 66 666.7 Hz, input speeds and loads (High/Low) in the file names.
# Usage: python train.py task=detection data=phm2009   (task=diagnosis: the case as the class)
# The derived signal store is built on first use by gearnet.io.phm2009.ensure_store; the rate,
# channels, tachometer and tooth counts are the published ones, not settings.
kind: phm2009
# Folder of the published files (<case>_<speed>hz_<load>_<acquisition>.zip).
root: ../shared/data/phm2009-gearbox
# spur (default: spur 1 healthy, spur 2-4 faulty) or helical (helical 1 healthy, helical 2 chipped).
gearbox: spur
# Window length in revolutions of the input shaft at the slowest speed (>= 10 for the TSA). 16: the
# output shaft turns 0.2 x the input, and its TSA needs 2 whole revolutions of it; 10 input
# revolutions hold 1.99 at the rig's real 29.87 Hz of its "30 Hz" (16: 35556 samples, 7 windows a
# 4 s file at every speed).
window_revolutions: 16
# Window overlap as a fraction in [0, 1).
overlap: 0.0
# Input speeds to import in Hz (null: every speed in the folder).
speeds_hz: null
# Evaluation protocol (every file is one run: its windows stay on one side):
#   leave_speeds_out      - test on input speeds never seen in training (data.test_speeds_hz;
#                           null: repeat r holds out the (seed + r) mod n-th of the n speeds)
#   leave_load_out        - test on a load never seen in training (data.test_load: High or Low; null: by seed)
#   leave_acquisition_out - test on acquisitions never seen in training (data.test_acquisitions; null: by seed)
#   stratified            - a per-class grouped 80/20 split over files
protocol: leave_speeds_out
test_speeds_hz: null
test_load: null
test_acquisitions: null
test_fraction: 0.2
# Grouped carve-out of the training split for ANFIS checkpoint selection.
val_fraction: 0.1
# Folder of cached stores; the file name encodes the settings and a hash of them and of the files.
cache_dir: ${paths.data_dir}/phm2009
# Explicit store path (overrides cache_dir and the derived name).
path: null
# The cases to import (null: every case of the gearbox). '["spur 2","spur 3"]' with task=diagnosis
# compares the chipped 32T + eccentric 48T against the eccentric 48T alone: the chip in isolation.
cases: null
