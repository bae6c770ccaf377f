# LIBERO-90 as LIBERO's own download lays it out: data/libero/libero_90/*_demo.hdf5.
# Two 128x128 cameras and 9-d proprio (gripper 2 + joints 7); images are stored upside down
# (OpenGL) and turned upright by the reader, exactly as the LIBERO env wrapper does.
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
  seed: 0
  shift_pad: 6
  task_embedding: minilm
