# Stage I + II on LIBERO-90: two 128x128 cameras through ResNet-T encoders with FiLM on the task
# embedding, 9-d proprio, GMM decoder (5 modes, beta=0.01), C=10, |V|=200, T=10, K=3.
# Data: LIBERO's own download; data/libero/libero_90/*_demo.hdf5 (see README).
# Run:  prise fit --config configs/libero90.yaml --trainer.devices=8 --trainer.strategy=ddp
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
        name: libero90_pretrain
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
      agentview_rgb: resnet_film
      eye_in_hand_rgb: resnet_film
      proprio: mlp
    latent_dim: 256
    depth: 4
    heads: 8
    dropout: 0.1
    num_codes: 10
    code_dim: 64
    decoder: gmm
    gmm_modes: 5
    beta: 0.01
    lr: 0.0001
data:
  class_path: prise.data.datamodule.DemoDataModule
  init_args:
    data_dir: data/libero
    tasks: [libero_90]
    history: 10
    future: 3
    obs_keys:
      agentview_rgb: agentview_rgb
      eye_in_hand_rgb: eye_in_hand_rgb
      proprio: [gripper_states, joint_states]
    batch_size: 64
    num_workers: 8
    val_fraction: 0.02
    shift_pad: 6
    task_embedding: minilm
    pin_memory: true
