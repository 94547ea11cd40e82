# Run directories: logs/<task>/runs/<date_time>/ and logs/<task>/multiruns/<date_time>/<job>/
run:
  dir: ${paths.log_dir}/${task.name}/runs/${now:%Y-%m-%d_%H-%M-%S}
sweep:
  dir: ${paths.log_dir}/${task.name}/multiruns/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}
job:
  chdir: false
