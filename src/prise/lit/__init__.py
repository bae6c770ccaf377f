"""LightningModules: stage-I pretraining, skill-token policies, baselines."""
