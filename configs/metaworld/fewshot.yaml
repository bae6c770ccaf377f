# PRISE 5-shot adaptation on one held-out MetaWorld task, as in the paper: 84x84 corner frames
# + 8-d proprio, 5 demos, K = 3, rollouts every 30 epochs (10 evaluations). A GPU run.
# Needs: the stage-I checkpoint of configs/metaworld/pretrain.yaml, and the held-out demos:
#   prise-data metaworld --tasks heldout5 --demos 5 --obs pixels --out data/metaworld
# Run:  prise fit --config configs/metaworld/fewshot.yaml --data.init_args.tasks='[hand-insert-v3]'
seed_everything: 0
trainer:
  accelerator: auto
  devices: 1
  precision: bf16-mixed  # as the pretraining (the frozen encoder was trained under it); rollouts too
  max_epochs: 300
  log_every_n_steps: 10
  logger:  # run folder: <save_dir>/<name>/<method>-<suite>-<tasks>-s<seed>
    - class_path: lightning.pytorch.loggers.CSVLogger  # metrics.csv, for scripts
      init_args:
        save_dir: runs
        name: metaworld_fewshot
    - class_path: prise.tracking.wandb_logger.WandbRunLogger  # offline unless logged in
      init_args:
        project: prise
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        save_last: true
    - class_path: prise.callbacks.rollout_evaluation.RolloutEvaluation
      init_args:
        episodes_per_task: 10
        every_n_epochs: 30
        num_envs: 10
        video: true
model:
  class_path: prise.lit.skill_policy.SkillPolicy
  init_args:
    pretrained: runs/metaworld_pretrain/pretrain-metaworld-mt45-s0/checkpoints/prise_stage1.ckpt
    mode: fewshot
    vocabulary: bpe
    relabel: greedy
    horizon: 3
    lr: 0.0001
data:
  class_path: prise.data.datamodule.DemoDataModule
  init_args:
    data_dir: data/metaworld
    tasks: [hand-insert-v3]
    max_demos_per_task: 5
    history: 10
    future: 3
    obs_keys:
      corner_rgb: corner_rgb
      proprio: proprio
    batch_size: 64
    val_fraction: 0.0
    shift_pad: 4
    task_embedding: minilm
