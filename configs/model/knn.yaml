# k-nearest neighbours on the same selected, standardised features.
name: knn
kind: sklearn
estimator:
  _target_: sklearn.neighbors.KNeighborsClassifier
  n_neighbors: 5
  weights: uniform
