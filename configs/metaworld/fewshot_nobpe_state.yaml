# PRISE without BPE (vocabulary = the C codes), 5-shot adaptation on one held-out MetaWorld task, state observations, 2 CPU cores.
# Needs: the stage-I checkpoint of configs/metaworld/pretrain_state.yaml, and the held-out demos:
#   prise-data metaworld --tasks heldout5 --demos 5 --obs state --out data/metaworld_state
# Run:  prise fit --config configs/metaworld/fewshot_nobpe_state.yaml --data.init_args.tasks='[hand-insert-v3]'
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: 60
  log_every_n_steps: 10
  logger:  # run folder: <save_dir>/<name>/<method>-<suite>-<tasks>-s<seed>
    - class_path: lightning.pytorch.loggers.CSVLogger  # metrics.csv, for scripts
      init_args:
        save_dir: runs
        name: metaworld_fewshot_nobpe_state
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
        every_n_epochs: 20
        num_envs: 10
        video: true
model:
  class_path: prise.lit.skill_policy.SkillPolicy
  init_args:
    pretrained: runs/metaworld_pretrain_state/pretrain-metaworld-mt45-s0/checkpoints/prise_stage1.ckpt
    mode: fewshot
    vocabulary: codes
    relabel: greedy
    horizon: 3
    lr: 0.0003
data:
  class_path: prise.data.datamodule.DemoDataModule
  init_args:
    data_dir: data/metaworld_state
    tasks: [hand-insert-v3]
    max_demos_per_task: 5
    history: 10
    future: 3
    obs_keys:
      state: state
    batch_size: 64
    val_fraction: 0.0
    shift_pad: 0
    task_embedding: minilm
