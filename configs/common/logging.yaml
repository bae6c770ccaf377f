# metrics.csv for scripts, and a wandb run (offline unless logged in; `wandb sync` later).
trainer.logger:
  - class_path: lightning.pytorch.loggers.CSVLogger
    init_args:
      save_dir: runs
  - class_path: prise.training.tracking.wandb_logger.WandbRunLogger
    init_args:
      project: prise
