# PRISE 5-shot adaptation on one held-out MetaWorld task, state observations, 2 CPU cores: the
# paper's protocol shape (5 demos, K = 3, batch 128, 40 rollouts per evaluation, 10 evaluations,
# best and final recorded) with a CPU step budget of 6,000 steps (the paper: 30,000), lr 3e-4.
# Why 6,000: the 10 evaluations alone take 2.5-4 min here, so a 6,000-step run is ~5 min and the
# 120 runs of the study (6 methods x 5 tasks x 4 seeds) fit ~12 h; at 30,000 steps they would
# take ~25 h. Needs the stage-I checkpoint of pretrain_state.yaml and the held-out demos:
#   prise-data metaworld --tasks heldout5 --demos 25 --obs state --out data/metaworld_state
# (the study keeps 5 per run, drawn by its seed: --data.init_args.demo_seed=SEED; unset, the first 5)
# Run:  prise fit --config configs/metaworld/fewshot_state.yaml --data.init_args.tasks='[hand-insert-v3]'
# Without BPE: add --model.init_args.vocabulary=codes. The paper's budget: add
#   --trainer.max_steps=30000 --checkpoint.every_n_train_steps=3000 and every_n_steps: 3000 below.
config: data_state.yaml
experiment: metaworld_fewshot_state
trainer.max_epochs: null
trainer.max_steps: 6000
trainer.log_every_n_steps: 50
checkpoint.every_n_train_steps: 600  # one per evaluation (few-shot epochs are a few steps long)
trainer.callbacks:
  - class_path: prise.training.callbacks.rollout_evaluation.RolloutEvaluation
    init_args: {episodes_per_task: 40, every_n_steps: 600, num_envs: 10, video: true, video_every_n_evals: 5, test_seed: 2000}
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
    lr: 0.0003
data.init_args.tasks: [hand-insert-v3]
data.init_args.max_demos_per_task: 5
data.init_args.batch_size: 128
data.init_args.val_fraction: 0.0
