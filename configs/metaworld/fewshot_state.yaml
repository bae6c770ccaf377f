# PRISE 5-shot adaptation on one held-out MetaWorld task, state observations, 2 CPU cores.
# Needs the stage-I checkpoint of pretrain_state.yaml and the held-out demos:
#   prise-data metaworld --tasks heldout5 --demos 5 --obs state --out data/metaworld_state
# Run:  prise fit --config configs/metaworld/fewshot_state.yaml --data.init_args.tasks='[hand-insert-v3]'
# Without BPE: add --model.init_args.vocabulary=codes
config: data_state.yaml
experiment: metaworld_fewshot_state
trainer.max_epochs: 60
trainer.callbacks:
  - class_path: prise.callbacks.rollout_evaluation.RolloutEvaluation
    init_args: {episodes_per_task: 10, every_n_epochs: 20, num_envs: 10, video: true}
model:
  class_path: prise.lit.skill_policy.SkillPolicy
  init_args:
    pretrained: runs/metaworld_pretrain_state/pretrain-metaworld-mt45-s0/checkpoints/prise_stage1.ckpt
    mode: fewshot
    vocabulary: bpe
    relabel: greedy
    horizon: 3
    lr: 0.0003
data.init_args.tasks: [hand-insert-v3]
data.init_args.max_demos_per_task: 5
data.init_args.batch_size: 64
data.init_args.val_fraction: 0.0
