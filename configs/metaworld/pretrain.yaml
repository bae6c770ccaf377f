# Stage I + II on MetaWorld MT45 as in the paper: 84x84 corner frames + 8-d proprio, C=10,
# |V|=200, T=10, K=3, deterministic decoder (beta=1). A GPU run.
# Data: prise-data metaworld --tasks mt45 --demos 100 --obs pixels --workers 8 --out data/metaworld
# Run:  prise fit --config configs/metaworld/pretrain.yaml
seed_everything: 0
trainer:
  accelerator: auto
  devices: 1
  precision: bf16-mixed
  max_steps: 100000
  val_check_interval: 5000
  check_val_every_n_epoch: null
  limit_val_batches: 50
  log_every_n_steps: 50
  logger:  # run folder: <save_dir>/<name>/<method>-<suite>-<tasks>-s<seed>
    - class_path: lightning.pytorch.loggers.CSVLogger  # metrics.csv, for scripts
      init_args:
        save_dir: runs
        name: metaworld_pretrain
    - class_path: prise.tracking.wandb_logger.WandbRunLogger  # offline unless logged in
      init_args:
        project: prise
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        save_last: true
        every_n_train_steps: 10000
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
      corner_rgb: drq
      proprio: mlp
    latent_dim: 256
    depth: 4
    heads: 8
    dropout: 0.1
    num_codes: 10
    code_dim: 64
    decoder: deterministic
    beta: 1.0
    lr: 0.0001
data:
  class_path: prise.data.datamodule.DemoDataModule
  init_args:
    data_dir: data/metaworld
    tasks: [mt45]
    history: 10
    future: 3
    obs_keys:
      corner_rgb: corner_rgb
      proprio: proprio
    batch_size: 64
    num_workers: 8
    val_fraction: 0.05
    shift_pad: 4
    task_embedding: minilm
    pin_memory: true
