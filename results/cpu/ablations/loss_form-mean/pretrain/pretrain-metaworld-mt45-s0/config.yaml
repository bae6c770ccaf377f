# lightning.pytorch==2.6.6
seed_everything: 0
trainer:
  accelerator: cpu
  strategy: auto
  devices: 1
  num_nodes: 1
  precision: 32-true
  logger:
  - class_path: lightning.pytorch.loggers.CSVLogger
    init_args:
      save_dir: runs
      name: lightning_logs
      version: null
      prefix: ''
      flush_logs_every_n_steps: 100
  - class_path: prise.training.tracking.wandb_logger.WandbRunLogger
    init_args:
      project: prise
      mode: auto
      name: null
      group: null
      save_dir: runs
      entity: null
      tags: null
      id: null
  callbacks:
  - class_path: prise.training.callbacks.code_usage_plot.CodeUsagePlot
    init_args:
      every_n_epochs: 1
  - class_path: prise.training.callbacks.skill_tokenization.SkillTokenization
    init_args:
      vocab_size: 200
      min_frequency: 5
      max_token_length: 20
      use_bpe: true
      top_k: 20
  fast_dev_run: false
  max_epochs: 7
  min_epochs: null
  max_steps: -1
  min_steps: null
  max_time: null
  limit_train_batches: null
  limit_val_batches: 20
  limit_test_batches: null
  limit_predict_batches: null
  overfit_batches: 0.0
  val_check_interval: null
  check_val_every_n_epoch: 1
  num_sanity_val_steps: null
  log_every_n_steps: 25
  enable_checkpointing: null
  enable_progress_bar: null
  enable_model_summary: null
  accumulate_grad_batches: 1
  gradient_clip_val: null
  gradient_clip_algorithm: null
  deterministic: null
  benchmark: null
  inference_mode: true
  use_distributed_sampler: true
  profiler: null
  detect_anomaly: false
  barebones: false
  plugins: null
  sync_batchnorm: false
  reload_dataloaders_every_n_epochs: 0
  default_root_dir: /work/run/runs/metaworld_cpu/ablations/loss_form-mean/pretrain
  enable_autolog_hparams: true
  model_registry: null
model:
  class_path: prise.actions.prise.pretraining.PrisePretraining
  init_args:
    network:
      encoders:
        state: mlp
      latent_dim: 64
      depth: 2
      heads: 4
      dropout: 0.0
      num_codes: 10
      code_dim: 32
      vq_beta: 0.25
      restart_dead_codes: true
      decoder: deterministic
      decoder_hidden: 128
      gmm_modes: 5
    beta: 1.0
    loss_form: mean
    dynamics: true
    lr: 0.0003
    weight_decay: 0.0
data:
  class_path: prise.data.datamodule.DemoDataModule
  init_args:
    data_dir: data/metaworld_state
    tasks:
    - mt45
    max_demos_per_task: null
    history: 10
    future: 3
    obs_keys:
      state: state
    batch_size: 256
    num_workers: 0
    val_fraction: 0.05
    seed: 0
    cache_images: false
    shift_pad: 0
    color_jitter: 0.0
    task_embedding: none
    pin_memory: false
    demo_seed: null
experiment: metaworld_pretrain_state
checkpoint:
  dirpath: null
  filename: null
  monitor: null
  verbose: false
  save_last: true
  save_top_k: 1
  save_on_exception: false
  save_weights_only: false
  mode: min
  auto_insert_metric_name: true
  every_n_train_steps: null
  train_time_interval: null
  every_n_epochs: null
  save_on_train_epoch_end: null
  enable_version_counter: true
ckpt_path: null
weights_only: null
