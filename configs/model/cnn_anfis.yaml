# A deep front end for the ANFIS layer (docs/deep.md): the window as the model sees it
# (model.input) -> the WDCNN convolutional trunk (Zhang et al., Sensors 2017, 17, 425) -> n_features
# learned features -> batch normalisation -> the existing ANFISLayer (Gaussian MFs, product
# t-norm, normalised firing strengths, linear consequents) -> class scores; trained end to end
# under Lightning (trainer.max_epochs from configs/trainer/signal.yaml).
defaults:
  - override /trainer@_global_.trainer: signal
  - _self_
name: cnn_anfis
kind: signal
# raw (the window as stored) | angle (resampled to the shaft angle: model.input_revolutions whole
# revolutions x features.gear.samples_per_rev, with the speed source of the gear metrics) |
# residual (the TSA residual of those revolutions: mesh harmonics and shaft orders removed)
input: raw
input_revolutions: null      # null = the whole revolutions every window of the store holds
n_features: 4                # k learned features = ANFIS inputs
n_mfs: 2                     # Gaussian MFs per feature (grid: n_mfs^k rules)
rules: grid                  # grid | cluster
n_rules: null                # for rules=cluster
# false: every parameter by Adam on the cross-entropy of the ANFIS scores; true: Jang's
# least-squares step for the consequents once per epoch (one-hot targets, relative ridge
# model.ridge; null = 0.1), the trunk and the premises by Adam on the squared error.
hybrid: false
ridge: null
lr: 3.0e-3
weight_decay: 0.0
batch_size: 64
# model.tune=true: grid searched by the grouped inner CV of the training split (as every model,
# docs/evaluation.md), each candidate trained for trainer.max_epochs. 2 x 2 = 4 candidates.
tune: false
tune_grid:
  lr: [1.0e-3, 3.0e-3]
  n_features: [3, 5]
class_weight: null
