# Quickstart 5-shot BC from scratch on one held-out task (30 epochs, rollouts at epochs 15 and 30).
# Part of `make quickstart`; by hand, after configs/quickstart/pretrain.yaml:
#   prise-data metaworld --tasks stick-pull-v3 --demos 5 --obs state --out data/quickstart
#   prise fit --config configs/quickstart/bc.yaml
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  max_epochs: 30
  log_every_n_steps: 10
  logger:  # run folder: <save_dir>/<name>/<method>-<suite>-<tasks>-s<seed>
    - class_path: lightning.pytorch.loggers.CSVLogger  # metrics.csv, for scripts
      init_args:
        save_dir: runs/quickstart
        name: fewshot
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
        every_n_epochs: 15
        num_envs: 10
        video: true
model:
  class_path: prise.lit.bc_policy.BCPolicy
  init_args:
    pretrained: null
    decoder: deterministic
    encoders:
      state: mlp
    latent_dim: 64
    depth: 2
    heads: 4
    lr: 0.0003
data:
  class_path: prise.data.datamodule.DemoDataModule
  init_args:
    data_dir: data/quickstart
    tasks: [stick-pull-v3]
    max_demos_per_task: 5
    history: 10
    future: 3
    obs_keys:
      state: state
    batch_size: 64
    val_fraction: 0.0
    shift_pad: 0
    task_embedding: minilm
