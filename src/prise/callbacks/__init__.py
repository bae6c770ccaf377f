"""Lightning callbacks: stage-II tokenization, rollout evaluation, plots."""
