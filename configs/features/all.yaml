# The paper's 13 indicators followed by the 8 TSA gear metrics (21 candidates per channel).
# Usage: python train.py features=all   (same as features.set=all)
defaults:
  - default
  - _self_

set: all
