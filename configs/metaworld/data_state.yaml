# MetaWorld with the 39-d state, on CPU: prise-data metaworld --obs state --out data/metaworld_state
config: ../common/cpu.yaml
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
    task_embedding: none  # the paper's MetaWorld models have no language input; minilm adds one
