# MetaWorld demos with state observations (laptop scale, 2 CPU cores).
# Generate first: prise-data metaworld --tasks mt45 --demos 100 --obs state --out data/metaworld_state
class_path: prise.data.datamodule.DemoDataModule
init_args:
  data_dir: data/metaworld_state
  tasks: [mt45]
  history: 10
  future: 3
  obs_keys:
    state: state
  batch_size: 64
  num_workers: 0
  val_fraction: 0.05
  seed: 0
  shift_pad: 0
  task_embedding: minilm
