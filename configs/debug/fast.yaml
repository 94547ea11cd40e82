# @package _global_
# A tiny run for tests and smoke checks: a small dataset (its own file), few epochs, no progress bar.
data:
  name: fast
  segments_per_class: 26
  units_per_class: 2   # 2 runs per class: one gear set each (protocol unit: one trains, one tests)
trainer:
  max_epochs: 5
  enable_progress_bar: false
