# k-nearest neighbours on the same selected, standardised features.
name: knn
kind: sklearn
estimator:
  _target_: sklearn.neighbors.KNeighborsClassifier
  n_neighbors: 5
  weights: uniform
# model.tune=true: grid searched by inner grouped CV on the training split (docs/evaluation.md).
# 6 x 2 = 12 candidates.
tune: false
tune_grid:
  n_neighbors: [1, 3, 5, 9, 15, 25]
  weights: [uniform, distance]
# Class weights are not supported by this model; model.class_weight=balanced is refused.
class_weight: null
