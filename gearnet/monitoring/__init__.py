"""Condition monitoring over a gear's life: each unit against its own healthy baseline.

* :mod:`.baseline` - baseline-referenced features of one unit's inspections (the TSA difference
  against the baseline TSA, NA4*/FM4*-style metrics normalised by the baseline, z-scores of the
  indicators and gear metrics).
* :mod:`.oneclass` - one-class models fitted on healthy data alone (Hotelling T^2 / Mahalanobis)
  and alarm thresholds at a stated false-alarm rate.
* :mod:`.rul` - remaining-useful-life estimators on a health indicator (exponential degradation
  with a Bayesian update).
* :mod:`.prognostics` - prognostic metrics (alpha-lambda accuracy, PHM08 score, prognostic
  horizon, RUL RMSE).

Every function takes arrays and plain values; the training task (``task=monitor``,
``task=novelty``) and ``gearnet monitor`` turn the config into them.
"""

__all__: list[str] = []
