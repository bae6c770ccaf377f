"""Run names and folders, the appending CSV logger and offline-first wandb."""
