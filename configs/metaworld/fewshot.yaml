# PRISE 5-shot adaptation on one held-out MetaWorld task, as in the paper: pixels + proprio,
# 5 demos, K = 3, rollouts every 30 epochs (10 evaluations). A GPU run, bf16 like its pretraining.
# Needs the stage-I checkpoint of pretrain.yaml and the held-out demos:
#   prise-data metaworld --tasks heldout5 --demos 5 --obs pixels --out data/metaworld
# Run:  prise fit --config configs/metaworld/fewshot.yaml --data.init_args.tasks='[hand-insert-v3]'
# Without BPE: add --model.init_args.vocabulary=codes
config: data_pixels.yaml
experiment: metaworld_fewshot
trainer.max_epochs: 300
trainer.log_every_n_steps: 10
trainer.callbacks:
  - class_path: prise.callbacks.rollout_evaluation.RolloutEvaluation
    init_args: {episodes_per_task: 10, every_n_epochs: 30, num_envs: 10, video: true}
model:
  class_path: prise.lit.skill_policy.SkillPolicy
  init_args:
    pretrained: runs/metaworld_pretrain/pretrain-metaworld-mt45-s0/checkpoints/prise_stage1.ckpt
    mode: fewshot
    vocabulary: bpe
    relabel: greedy
    horizon: 3
    lr: 0.0001
data.init_args.tasks: [hand-insert-v3]
data.init_args.max_demos_per_task: 5
data.init_args.num_workers: 0
data.init_args.val_fraction: 0.0
data.init_args.pin_memory: false
