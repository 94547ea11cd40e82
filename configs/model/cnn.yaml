# WDCNN (Zhang et al., "A new deep learning model for fault diagnosis with good anti-noise and
# domain adaptation ability on raw vibration signals", Sensors 2017, 17, 425): a 1-D CNN whose
# first convolution has a wide kernel (64 samples, stride 16), four small convolutions, a fully
# connected layer and a softmax head, on the same inputs as model=cnn_anfis (docs/deep.md).
defaults:
  - override /trainer@_global_.trainer: signal
  - _self_
name: cnn
kind: signal
input: raw                   # raw | angle | residual (as model=cnn_anfis)
input_revolutions: null
hidden: 100                  # units of the fully connected layer (WDCNN: 100)
dropout: 0.0
lr: 1.0e-3
weight_decay: 0.0
batch_size: 64
# model.tune=true: grid searched by the grouped inner CV of the training split. 2 x 2 = 4 candidates.
tune: false
tune_grid:
  lr: [1.0e-3, 3.0e-3]
  dropout: [0.0, 0.5]
class_weight: null
