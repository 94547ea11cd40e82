# Any existing gearnet signal store (from `gearnet simulate` or `gearnet import`), used as is.
# Usage: python train.py data=store data.path=/path/to/file.h5
# The window is fixed when the store is written (gearnet import --segment-samples N,
# gearnet simulate data.segment_s=...): every segment of the file is one window, so there is no
# data.window_samples here (only data=spectraquest has it: train.py builds that store itself).
kind: store
name: store
path: ???                 # required: the .h5 file
protocol: stratified      # stratified | unit | run | leave_loads_out | train_low_test_high
test_fraction: 0.2
val_fraction: 0.1         # grouped carve-out of the training split for checkpoint selection
test_loads: []
load_threshold: null
shaft_hz: null            # shaft speed (Hz) for features.set=gear|all; null = the store's speed field
