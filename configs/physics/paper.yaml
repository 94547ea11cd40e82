# The paper's physics (Habbouche et al. 2025, section 3.7): the linear parametric mesh
# k_t(theta_nominal) (delta + mu delta'), ideal involute profiles.  Selected by data=simulated_ideal.
defaults:
  - default
  - _self_
name: paper
mesh: linear
tip_relief_kind: none
# the paper's torque balance (the linear mesh uses no drive states whatever this says)
drive: constant_torque
