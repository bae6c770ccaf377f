# MetaWorld as in the paper, on a GPU: 84x84 corner frames + 8-d proprio.
# prise-data metaworld --obs pixels --workers 8 --out data/metaworld
config: ../common/gpu.yaml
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
    shift_pad: 2  # the authors' MetaWorld shift, +-2 px (this config used 4 before)
    task_embedding: none  # the paper's MetaWorld models have no language input; minilm adds one
    pin_memory: true
