# Lightning Trainer settings (ANFIS). The paper trains for 200 epochs.
max_epochs: 200
accelerator: cpu
devices: 1
# auto: one process; ddp: data-parallel on trainer.devices processes (model=cnn_anfis, model=cnn;
# gloo on CPU, nccl on GPUs: trainer.accelerator=gpu trainer.devices=N; docs/cluster.md)
strategy: auto
deterministic: true
enable_progress_bar: null      # null: on only when stdout is a terminal (no carriage returns in logs)
log_every_n_steps: 1
enable_model_summary: false
num_threads: 1               # torch.set_num_threads for the run (small full-batch problems)
