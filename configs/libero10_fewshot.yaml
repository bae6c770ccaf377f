# PRISE 5-shot on LIBERO-LONG (LIBERO-10), the first 8 tasks as in the paper (PRISE 52.7%): the
# LIBERO-90 stage-I checkpoint, 5 demos per task, cross-entropy + decoder fine-tuning, rollouts
# in the LIBERO simulator. LIBERO-10 files: data/libero/libero_10/ (LIBERO's download).
#   prise fit --config configs/libero10_fewshot.yaml
seed_everything: 0
trainer:
  accelerator: auto
  devices: 1
  precision: bf16-mixed
  max_epochs: 100
  log_every_n_steps: 50
  logger:  # run folder: <save_dir>/<name>/<method>-<suite>-<tasks>-s<seed>
    - class_path: lightning.pytorch.loggers.CSVLogger  # metrics.csv, for scripts
      init_args:
        save_dir: runs
        name: libero10_fewshot
    - class_path: prise.tracking.wandb_logger.WandbRunLogger  # offline unless logged in
      init_args:
        project: prise
  callbacks:
    - class_path: lightning.pytorch.callbacks.ModelCheckpoint
      init_args:
        save_last: true
    - class_path: prise.callbacks.rollout_evaluation.RolloutEvaluation
      init_args:
        episodes_per_task: 20
        every_n_epochs: 10
        num_envs: 8
        video: true
model:
  class_path: prise.lit.skill_policy.SkillPolicy
  init_args:
    pretrained: runs/libero90_pretrain/pretrain-libero-libero_90-s0/checkpoints/prise_stage1.ckpt
    mode: fewshot
    vocabulary: bpe
    relabel: greedy
    horizon: 3
    lr: 0.0001
data:
  class_path: prise.data.datamodule.DemoDataModule
  init_args:
    data_dir: data/libero
    tasks:
      - LIVING_ROOM_SCENE2_put_both_the_alphabet_soup_and_the_tomato_sauce_in_the_basket
      - LIVING_ROOM_SCENE2_put_both_the_cream_cheese_box_and_the_butter_in_the_basket
      - KITCHEN_SCENE3_turn_on_the_stove_and_put_the_moka_pot_on_it
      - KITCHEN_SCENE4_put_the_black_bowl_in_the_bottom_drawer_of_the_cabinet_and_close_it
      - LIVING_ROOM_SCENE5_put_the_white_mug_on_the_left_plate_and_put_the_yellow_and_white_mug_on_the_right_plate
      - STUDY_SCENE1_pick_up_the_book_and_place_it_in_the_back_compartment_of_the_caddy
      - LIVING_ROOM_SCENE6_put_the_white_mug_on_the_plate_and_put_the_chocolate_pudding_to_the_right_of_the_plate
      - LIVING_ROOM_SCENE1_put_both_the_alphabet_soup_and_the_cream_cheese_box_in_the_basket
    max_demos_per_task: 5
    history: 10
    future: 3
    obs_keys:
      agentview_rgb: agentview_rgb
      eye_in_hand_rgb: eye_in_hand_rgb
      proprio: [gripper_states, joint_states]
    batch_size: 64
    num_workers: 8
    val_fraction: 0.0
    shift_pad: 6
    task_embedding: minilm
    pin_memory: true
