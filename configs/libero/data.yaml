# LIBERO as in the paper, on GPUs: two 128x128 cameras + 9-d proprio, LIBERO's own HDF5 files
# (data/libero/libero_90/*_demo.hdf5, data/libero/libero_10/*_demo.hdf5; see README).
config: ../common/gpu.yaml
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
