# PRISE 5-shot adaptation on one held-out MetaWorld task, state observations, 2 CPU cores: the
# paper's protocol shape (5 demos, K = 3, batch 128, 40 rollouts per evaluation, 10 evaluations,
# best and final recorded) with a CPU budget of 10,000 steps at lr 1e-4 (the paper: 30,000 at 1e-4).
# The budget was chosen on pretraining tasks' validation demos, for every method of the study alike
# (`prise-study cpu --choose fewshot_budget`: PRISE and BC pretrained on 5 demos of peg-insert-side
# and assembly, lr 1e-4 or 3e-4, 1,000 to 10,000 steps; docs/results.md), never on held-out success;
# 10,000 is the longest it tried, bounded by what the study costs here. (Before issue 32: 6,000 at 3e-4.)
# Needs the stage-I checkpoint of pretrain_state.yaml and the held-out demos:
#   prise-data metaworld --tasks heldout5 --demos 25 --obs state --out data/metaworld_state
# (the study keeps 5 per run, drawn by its seed: --data.init_args.demo_seed=SEED; unset, the first 5)
# Run:  prise fit --config configs/metaworld/fewshot_state.yaml --data.init_args.tasks='[hand-insert-v3]'
# Without BPE: add --model.init_args.vocabulary=codes. The paper's budget: add
#   --trainer.max_steps=30000 --checkpoint.every_n_train_steps=3000 and every_n_steps: 3000 below.
config: data_state.yaml
experiment: metaworld_fewshot_state
trainer.max_epochs: null
trainer.max_steps: 10000
trainer.log_every_n_steps: 50
checkpoint.every_n_train_steps: 1000  # one per evaluation (few-shot epochs are a few steps long)
trainer.callbacks:
  - class_path: prise.training.callbacks.rollout_evaluation.RolloutEvaluation
    init_args: {episodes_per_task: 40, every_n_steps: 1000, num_envs: 10, video: true, video_every_n_evals: 5, test_seed: 2000}
model:
  class_path: prise.policies.prise.skill_policy.SkillPolicy
  init_args:
    token_set: targets  # pi chooses among the demos' target tokens, as the authors' code (issue 32)
    pretrained: runs/metaworld_pretrain_state/pretrain-metaworld-mt45-s0/checkpoints/prise_stage1.ckpt
    mode: fewshot
    vocabulary: bpe
    relabel: greedy
    horizon: 3
    hidden_dim: 256  # the token head (the authors': 1024), sized for 2 CPU cores
    lr: 0.0001  # the budget choice's (docs/results.md)
data.init_args.tasks: [hand-insert-v3]
data.init_args.max_demos_per_task: 5
data.init_args.batch_size: 128
data.init_args.val_fraction: 0.0
