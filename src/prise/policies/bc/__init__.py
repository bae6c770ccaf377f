"""Behaviour cloning over raw actions, the paper's BC baselines: from scratch or on PRISE's
pretrained encoder (fine-tuned or frozen)."""
