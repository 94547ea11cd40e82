# The 8 TSA gear metrics (docs/features.md "Gear metrics"); everything else as features/default.
# Usage: python train.py features=gear   (same as features.set=gear)
defaults:
  - default
  - _self_

set: gear
