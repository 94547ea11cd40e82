# The default simulated dataset made less trivial (beyond the paper): measurement noise at a
# fixed SNR and +-10 % load variation between runs, so that classes have within-class spread.
# Usage: python train.py data=simulated_noisy [data.noise_snr_db=...]
defaults:
  - simulated
  - _self_

name: noisy_snr${data.noise_snr_db}
noise_snr_db: 20.0
load_jitter: 0.1
