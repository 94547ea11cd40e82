# @package _global_
# The paper's setup (Habbouche et al. 2025, section 3.7), as the simulator produced it before
# issue 10: linear parametric mesh (physics=paper), the missing tooth, no jitter, no runout, no
# noise, segments of exactly 2 revolutions.  Use it for the comparison with the paper.
# Usage: python train.py data=simulated_ideal
defaults:
  - /data/simulated@data
  - override /physics: paper
  - _self_

data:
  name: ideal
  classes:
    healthy: {}
    broken: {loss_fraction: 1.0, loss_mode: height}
    crack: {}
    chipped: {}
    pitting: {}
    wear: {}
  load_nm: 11.0    # the paper's rig load (the default dataset runs at half the design load)
  speed_jitter: 0.0
  load_jitter: 0.0
  iso_grade: null
  units_per_class: 1
  protocol: stratified
  noise_snr_db: null

# The paper's selection: the plain Fisher top k, no redundancy guard (docs/features.md).
features:
  redundancy: none
