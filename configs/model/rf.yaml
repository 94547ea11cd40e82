# Random forest on the same selected, standardised features.
name: rf
kind: sklearn
estimator:
  _target_: sklearn.ensemble.RandomForestClassifier
  n_estimators: 200
  random_state: ${seed}
  n_jobs: 1
