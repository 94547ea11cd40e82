# @package _global_
# A tiny run for tests and smoke checks: a small dataset, few epochs, no progress bar.
data:
  segments_per_class: 24
trainer:
  max_epochs: 5
  enable_progress_bar: false
