# RBF support-vector machine on the same selected, standardised features.
name: svm
kind: sklearn
estimator:
  _target_: sklearn.svm.SVC
  C: 1.0
  kernel: rbf
  gamma: scale
# model.tune=true: grid searched by inner grouped CV on the training split (docs/evaluation.md).
# Log grids, 4 x 4 = 16 candidates.
tune: false
tune_grid:
  C: [0.1, 1.0, 10.0, 100.0]
  gamma: [0.01, 0.1, 1.0, 10.0]
# null | balanced: weight classes inversely to their training frequency (detection is 1:5).
class_weight: null
