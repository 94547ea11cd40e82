# Run directories: logs/<task>/runs/<date_time_microseconds>/ and logs/<task>/multiruns/<date_time_microseconds>/<job>/
# (microseconds: two runs started in the same second get their own folders)
run:
  dir: ${paths.log_dir}/${task.name}/runs/${now:%Y-%m-%d_%H-%M-%S_%f}
sweep:
  dir: ${paths.log_dir}/${task.name}/multiruns/${now:%Y-%m-%d_%H-%M-%S_%f}
  subdir: ${hydra.job.num}
job:
  chdir: false
