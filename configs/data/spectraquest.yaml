# SpectraQuest Gearbox Fault Diagnostics Simulator recording (NREL/OpenEI 623): healthy vs one
# broken tooth, four accelerometers a1..a4, loads in percent in the file names (h30hzL / b30hzL).
# Usage: python train.py task=detection data=spectraquest data.root=../shared/data/spectraquest-gfd
# The derived signal store is built on first use by gearnet.io.spectraquest.ensure_store.
kind: spectraquest
# Folder holding h30hzL.csv.gz / b30hzL.csv.gz (required).
root: null
# Window length in samples (the study uses 256, 512, 1024 and 2048); part of the derived store's
# name. Only this data option has it: simulated/store files fix their window when written.
window_samples: 2048
# Accelerometers fed to the indicators (channel x indicator candidates for Fisher ranking).
channels: [a1, a2, a3, a4]
# Window overlap as a fraction in [0, 1); 0 = non-overlapping windows.
overlap: 0.0
# Contiguous block length in samples that splits are grouped on (run_id).
# null: one window per block without overlap, 8 windows' span with overlap.
block_samples: null
# Sampling rate in Hz. The publisher does not state it: null = unknown, stored as 1.0
# (time in samples). The time-domain indicators do not need it.
fs_hz: null
# Shaft speed (Hz) of the shaft carrying the monitored gear, for features.set=gear|all (the
# TSA gear metrics); null = the store's speed_rpm / 60 (here the rig's 30 Hz motor speed from the
# file names), which needs a known fs_hz as well.  Also set features.gear.teeth for this rig.
shaft_hz: null
# Evaluation protocol:
#   stratified          - stratified split by blocks (run_id), test_fraction of the blocks (paper's 80/20)
#   leave_loads_out     - test on the loads in test_loads, train on the others
#   train_low_test_high - train on loads <= load_threshold, test on loads above it
protocol: stratified
test_fraction: 0.2
# Grouped carve-out of the training split for ANFIS checkpoint selection (as data=simulated/store).
val_fraction: 0.1
test_loads: []
load_threshold: 50.0
# Folder of cached stores; the file name encodes the settings and a hash of them and of the files.
cache_dir: ${paths.data_dir}/spectraquest
# Explicit store path (overrides cache_dir and the derived name).
path: null
