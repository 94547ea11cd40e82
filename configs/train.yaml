# Root config of `python train.py` (and of `gearnet simulate`, which uses its data/physics part).
# Groups, in override order; see README "Configuration".
defaults:
  - _self_
  - task: diagnosis
  - physics: default
  - data: simulated
  - features: default
  - evaluation: default
  - trainer: default
  - model: anfis
  - logger: tensorboard
  - paths: default
  - hydra: default
  - debug: null

# Seed for data generation, splits and model initialisation (results are reproducible from the
# config saved in each run directory).
seed: 42
