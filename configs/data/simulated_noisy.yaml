# The default simulated dataset (contact physics, run-to-run variability) at a chosen noise level:
# one absolute noise level for the whole dataset, set from the healthy RMS at noise_snr_db.
# Usage: python train.py data=simulated_noisy [data.noise_snr_db=...]
defaults:
  - simulated
  - _self_

name: noisy_snr${data.noise_snr_db}
noise_snr_db: 20.0
load_jitter: 0.1
