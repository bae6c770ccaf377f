# lightning.pytorch==2.6.6
seed_everything: 1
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
  - class_path: prise.training.callbacks.rollout_evaluation.RolloutEvaluation
    init_args:
      episodes_per_task: 40
      every_n_epochs: 1
      every_n_steps: 1000
      tasks: null
      num_envs: 10
      workers: null
      max_steps: null
      seed: 1000
      test_episodes_per_task: null
      test_seed: 2000
      video: true
      video_episodes: 1
      video_every_n_evals: 5
      agent_options: null
      method: null
  fast_dev_run: false
  max_epochs: null
  min_epochs: null
  max_steps: 10000
  min_steps: null
  max_time: null
  limit_train_batches: null
  limit_val_batches: null
  limit_test_batches: null
  limit_predict_batches: null
  overfit_batches: 0.0
  val_check_interval: null
  check_val_every_n_epoch: 1
  num_sanity_val_steps: null
  log_every_n_steps: 50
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
  default_root_dir: /work/run/runs/metaworld_cpu/fewshot
  enable_autolog_hparams: true
  model_registry: null
model:
  class_path: prise.policies.bc.policy.BCPolicy
  init_args:
    pretrained: /work/run/runs/metaworld_cpu/pretrain/pretrain-metaworld-mt45-s1/checkpoints/prise_stage1.ckpt
    freeze_encoder: true
    network:
      encoders:
        state: mlp
      latent_dim: 64
      depth: 2
      heads: 4
      dropout: 0.0
      decoder: deterministic
      decoder_hidden: 128
      gmm_modes: 5
    lr: 0.0001
    weight_decay: 0.0
    stage1: null
data:
  init_args:
    data_dir: data/metaworld_state
    tasks:
    - box-close-v3
    max_demos_per_task: 5
    history: 10
    future: 3
    obs_keys:
      state: state
    batch_size: 128
    num_workers: 0
    val_fraction: 0.0
    seed: 0
    cache_images: false
    shift_pad: 0
    color_jitter: 0.0
    task_embedding: none
    pin_memory: false
    demo_seed: 1
  class_path: prise.data.datamodule.DemoDataModule
experiment: metaworld_bc_state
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
  every_n_train_steps: 1000
  train_time_interval: null
  every_n_epochs: null
  save_on_train_epoch_end: null
  enable_version_counter: true
ckpt_path: null
weights_only: null
