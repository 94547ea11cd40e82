# Where long work runs (gearnet simulate, the histories, gearnet transfer's simulated store, the
# detectability study): docs/cluster.md.
#   null            one machine, as before: data.n_jobs processes
#   local:N         a Dask LocalCluster of N single-threaded workers, started and stopped here
#   tcp://host:port a running Dask scheduler (`dask scheduler`, dask-jobqueue on SLURM/PBS)
# Needs Dask distributed for any address but null: pip install 'gearnet[cluster]'.
address: null
# seconds to try to reach a tcp:// scheduler, and to wait for its first worker
connect_timeout_s: 10
worker_timeout_s: 60
