"""Experiment tracking: wandb runs that work offline, and run names that say what ran."""
