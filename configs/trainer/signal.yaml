# Lightning Trainer settings of the signal models (model=cnn_anfis, model=cnn): as default.yaml,
# with fewer epochs (a CNN on raw windows converges in tens of epochs, not the ANFIS's 200).
defaults:
  - default
  - _self_

max_epochs: 40
