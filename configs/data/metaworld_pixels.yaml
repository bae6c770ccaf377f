# MetaWorld demos as in the paper: an 84x84 corner camera plus the reference's 8-d proprio.
# Generate first: prise-data metaworld --tasks mt45 --demos 100 --obs pixels --workers 2 --out data/metaworld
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
  num_workers: 4
  val_fraction: 0.05
  seed: 0
  shift_pad: 4
  task_embedding: minilm
