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
    shift_pad: 4  # the authors' TranslationAug(translation=8) pads 8 // 2 = 4 px (this config used 6 before)
    task_embedding: minilm
    pin_memory: true
    # LIBERO-90 is ~98 KB per step (two 128x128 frames): tens of GB for 4,500 demos, so frames are
    # read from the files (the OS page cache shares them across loader workers and DDP ranks)
    # rather than decoded per process; docs/results.md, "LIBERO data in memory".
    cache_images: false
