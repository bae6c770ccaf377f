# PRISE 5-shot adaptation on one held-out MetaWorld task, the paper's protocol: pixels + proprio,
# 5 demos, K = 3, 30,000 steps at batch 128 and lr 1e-4, 40 rollouts every 3,000 steps (10
# evaluations; results.json keeps each, prise-report shows the best and the final). A GPU run,
# bf16 like its pretraining. Needs the stage-I checkpoint of pretrain.yaml and the held-out demos:
#   prise-data metaworld --tasks heldout5 --demos 25 --obs pixels --out data/metaworld
# (the study keeps 5 per run, drawn by its seed: --data.init_args.demo_seed=SEED; unset, the first 5)
# Run:  prise fit --config configs/metaworld/fewshot.yaml --data.init_args.tasks='[hand-insert-v3]'
# Without BPE: add --model.init_args.vocabulary=codes
config: data_pixels.yaml
experiment: metaworld_fewshot
trainer.max_epochs: null
trainer.max_steps: 30000
trainer.log_every_n_steps: 50
checkpoint.every_n_train_steps: 3000  # one per evaluation (few-shot epochs are a few steps long)
trainer.callbacks:
  - class_path: prise.training.callbacks.rollout_evaluation.RolloutEvaluation
    init_args: {episodes_per_task: 40, every_n_steps: 3000, num_envs: 10, video: true, test_seed: 2000}
model:
  class_path: prise.policies.prise.skill_policy.SkillPolicy
  init_args:
    token_set: targets  # pi chooses among the demos' target tokens, as the authors' code (issue 32)
    pretrained: runs/metaworld_pretrain/pretrain-metaworld-mt45-s0/checkpoints/prise_stage1.ckpt
    mode: fewshot
    vocabulary: bpe
    relabel: greedy
    horizon: 3
    lr: 0.0001
data.init_args.tasks: [hand-insert-v3]
data.init_args.max_demos_per_task: 5
data.init_args.batch_size: 128
data.init_args.num_workers: 0
data.init_args.val_fraction: 0.0
data.init_args.pin_memory: false
