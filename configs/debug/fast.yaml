# @package _global_
# A tiny run for tests and smoke checks: a small dataset (its own file), few epochs, no progress bar.
data:
  name: fast
  segments_per_class: 26
trainer:
  max_epochs: 5
  enable_progress_bar: false
