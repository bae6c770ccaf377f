# Quickstart 5-shot PRISE on one held-out task (30 epochs, rollouts at epochs 15 and 30).
# Part of `make quickstart`; by hand, after configs/quickstart/pretrain.yaml:
#   prise-data metaworld --tasks stick-pull-v3 --demos 5 --obs state --out data/quickstart
#   prise fit --config configs/quickstart/fewshot.yaml
config: data.yaml
experiment: quickstart_fewshot
trainer.max_epochs: 30
checkpoint.every_n_epochs: 15
trainer.callbacks:
  - class_path: prise.training.callbacks.rollout_evaluation.RolloutEvaluation
    init_args: {episodes_per_task: 10, every_n_epochs: 15, num_envs: 10, video: true, test_seed: 2000}
model:
  class_path: prise.policies.prise.skill_policy.SkillPolicy
  init_args:
    token_set: targets  # pi chooses among the demos' target tokens, as the authors' code (issue 32)
    pretrained: runs/quickstart_pretrain/pretrain-metaworld-10tasks-s0/checkpoints/prise_stage1.ckpt
    mode: fewshot
    vocabulary: bpe
    relabel: greedy
    horizon: 3
    hidden_dim: 256  # the token head (the authors': 1024), sized for 2 CPU cores
    lr: 0.0003
data.init_args.tasks: [stick-pull-v3]
data.init_args.max_demos_per_task: 5
data.init_args.batch_size: 64
data.init_args.val_fraction: 0.0
