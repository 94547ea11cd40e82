# Paths never depend on the working directory: everything is anchored at the project root,
# which gearnet resolves from its own location (override with paths.root_dir=...).
root_dir: ${gearnet_root:}
data_dir: ${paths.root_dir}/datasets
log_dir: ${paths.root_dir}/logs
output_dir: ${hydra:runtime.output_dir}
