# Root config of `python train.py` (and of `gearnet simulate`, which uses its data/physics part).
# Groups, in override order; see README "Configuration".
defaults:
  - _self_
  - task: diagnosis
  - physics: default
  # features before data: a data config of the _global_ package (data=simulated_ideal) may set
  # features.* for its setup (the paper's plain top k); the command line still wins
  - features: default
  - data: simulated
  - evaluation: default
  - trainer: default
  - model: anfis
  - logger: tensorboard
  - paths: default
  - cluster: default
  - hydra: default
  - debug: null

# Seed for data generation, splits and model initialisation (results are reproducible from the
# config saved in each run directory).
seed: 42
