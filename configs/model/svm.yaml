# RBF support-vector machine on the same selected, standardised features.
name: svm
kind: sklearn
estimator:
  _target_: sklearn.svm.SVC
  C: 1.0
  kernel: rbf
  gamma: scale
