# Random forest on the same selected, standardised features.
name: rf
kind: sklearn
estimator:
  _target_: sklearn.ensemble.RandomForestClassifier
  n_estimators: 200
  random_state: ${seed}
  n_jobs: 1
# model.tune=true: grid searched by inner grouped CV on the training split (docs/evaluation.md).
# 2 x 2 x 2 = 8 candidates (max_features 1.0 = all features, sqrt = the classic forest).
tune: false
tune_grid:
  n_estimators: [50, 200]
  max_depth: [null, 8]
  max_features: [sqrt, 1.0]
# null | balanced: weight classes inversely to their training frequency (detection is 1:5).
class_weight: null
