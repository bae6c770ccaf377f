"""What runs around a LightningModule while it trains: the shared base module, callbacks (stage II,
rollout evaluation, plots), tracking (run folders, CSV and wandb loggers) and checkpoint files."""
