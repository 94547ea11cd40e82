# TensorBoard event files go to <run dir>/tensorboard (open with `make tensorboard`).
tensorboard:
  save_dir: ${paths.output_dir}
  name: tensorboard
  version: ""
  default_hp_metric: false
