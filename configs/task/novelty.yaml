# Novelty detection: a one-class model of the store's healthy windows alone (docs/novelty.md).
# Usage: python train.py task=novelty [data=spectraquest|data=phm2009] [features=gear]
name: novelty
healthy_class: healthy       # the store's healthy class (phm2009: spur 1 / helical 1 are stored as "healthy")
output_mode: classification  # unused: no ANFIS
class_codes: null
expected_classes: null
novelty:
  # target share of healthy windows flagged
  false_alarm_rate: 0.01
  # the one-class model: hotelling (Hotelling T^2 = squared Mahalanobis distance)
  model: hotelling
  # its covariance: ledoit_wolf (shrunk: invertible with few windows or collinear indicators, e.g. the
  # RMS and the standard deviation of a zero-mean signal) or none (the unbiased sample covariance)
  shrinkage: ledoit_wolf
  # the threshold's scores: the healthy training groups (runs, recordings, units) dealt into
  # round(1 / threshold_fraction) folds, each scored by a model fitted on the others
  threshold_fraction: 0.3
