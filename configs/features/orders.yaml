# The dimensionless order ratios of each shaft's TSA (docs/features.md "Order ratios", docs/novelty.md):
# shaft orders 1-3 and the first sidebands of mesh harmonics 1-3, each over its mesh amplitude, in log;
# NA4 and FM4.  Everything else as features/default (the TSA settings of features.gear included).
# Usage: python train.py task=novelty data=phm2009 features=orders   (same as features.set=orders)
defaults:
  - default
  - _self_

set: orders
