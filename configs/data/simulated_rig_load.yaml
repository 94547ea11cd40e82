# The default dataset at the paper's rig load: 11 N m on the pinion, 8 % of the pair's
# 139.2 N m design load (physics.design_load_nm), the load of Habbouche et al.'s test bench and of
# this project's releases before issue 29.  Everything else is configs/data/simulated.yaml; at this
# load the relief (designed for the design load) leaves a narrower loaded band, so the mild
# faults change the static TE less (docs/physics.md "Operating load").
defaults:
  - simulated
  - _self_
name: rig_load
load_nm: 11.0
