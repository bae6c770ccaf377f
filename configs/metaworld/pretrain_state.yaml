# Stage I + II on MetaWorld MT45 with state observations, sized for 2 CPU cores (<= 30 min).
# Data: prise-data metaworld --tasks mt45 --demos 100 --obs state --out data/metaworld_state
#       (add --noise 0.1 for more varied demonstrations)
# Run:  prise fit --config configs/metaworld/pretrain_state.yaml
seed_everything: 0
trainer:
  accelerator: cpu
  devices: 1
  precision: 32-true
  max_epochs: 3
  max_time: "00:00:28:00"
  log_every_n_steps: 25
  limit_val_batches: 20
  logger:  # run folder: <save_dir>/<name>/<method>-<suite>-<tasks>-s<seed>
    - class_path: lightning.pytorch.loggers.CSVLogger  # metrics.csv, for scripts
      init_args:
        save_dir: runs
        name: metaworld_pretrain_state
    - class_path: prise.tracking.wandb_logger.WandbRunLogger  # offline unless logged in
      init_args:
        project: prise
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        save_last: true
    - class_path: prise.callbacks.code_usage_plot.CodeUsagePlot
    - class_path: prise.callbacks.skill_tokenization.SkillTokenization
      init_args:
        vocab_size: 200
        min_frequency: 5
        max_token_length: 20
model:
  class_path: prise.lit.pretraining.PrisePretraining
  init_args:
    encoders:
      state: mlp
    latent_dim: 64
    depth: 2
    heads: 4
    dropout: 0.0
    num_codes: 10
    code_dim: 32
    decoder: deterministic
    beta: 1.0
    lr: 0.0003
data:
  class_path: prise.data.datamodule.DemoDataModule
  init_args:
    data_dir: data/metaworld_state
    tasks: [mt45]
    history: 10
    future: 3
    obs_keys:
      state: state
    batch_size: 256
    num_workers: 0
    val_fraction: 0.05
    shift_pad: 0
    task_embedding: minilm
