# PRISE 5-shot on one LIBERO-LONG (LIBERO-10) task, as in the paper: one policy per task, adapted
# from the LIBERO-90 stage-I checkpoint with 5 demos, cross-entropy + decoder fine-tuning, and
# rollouts in the LIBERO simulator (600 steps). The paper reports the first 8 tasks (PRISE 52.7%),
# each its own run; `prise-report` then takes each task's best checkpoint. LIBERO-10 files:
# data/libero/libero_10/ (LIBERO's download). For each of the 8 tasks listed below:
#   prise fit --config configs/libero/libero10_fewshot.yaml --data.init_args.tasks='[TASK]'
# The 8 tasks:
#   LIVING_ROOM_SCENE2_put_both_the_alphabet_soup_and_the_tomato_sauce_in_the_basket
#   LIVING_ROOM_SCENE2_put_both_the_cream_cheese_box_and_the_butter_in_the_basket
#   KITCHEN_SCENE3_turn_on_the_stove_and_put_the_moka_pot_on_it
#   KITCHEN_SCENE4_put_the_black_bowl_in_the_bottom_drawer_of_the_cabinet_and_close_it
#   LIVING_ROOM_SCENE5_put_the_white_mug_on_the_left_plate_and_put_the_yellow_and_white_mug_on_the_right_plate
#   STUDY_SCENE1_pick_up_the_book_and_place_it_in_the_back_compartment_of_the_caddy
#   LIVING_ROOM_SCENE6_put_the_white_mug_on_the_plate_and_put_the_chocolate_pudding_to_the_right_of_the_plate
#   LIVING_ROOM_SCENE1_put_both_the_alphabet_soup_and_the_cream_cheese_box_in_the_basket
# The GMM decoder's fine-tuning term keeps the stage-I beta (0.01) per step, as the authors' code
# (model.init_args.decoder_weight; its NLL can be negative and would otherwise favour long tokens).
# Protocol (paper): 30,000 steps at batch 64, lr 1e-4, 40 episodes every 3,000 steps (10 evaluations).
config: libero90_multitask.yaml
experiment: libero10_fewshot
trainer.max_epochs: null
trainer.max_steps: 30000
checkpoint.every_n_train_steps: 3000
trainer.callbacks:
  - class_path: prise.training.callbacks.rollout_evaluation.RolloutEvaluation
    init_args: {episodes_per_task: 40, every_n_steps: 3000, num_envs: 8, video: true, test_seed: 2000}
model.init_args.mode: fewshot
data.init_args.tasks: [LIVING_ROOM_SCENE2_put_both_the_alphabet_soup_and_the_tomato_sauce_in_the_basket]
data.init_args.max_demos_per_task: 5
data.init_args.val_fraction: 0.0
# 5 demos of one task are ~0.1-0.2 GB of frames: keep them decoded in memory (docs/results.md,
# "LIBERO data in memory"); LIBERO-90 (data.yaml) reads from the page cache instead.
data.init_args.cache_images: true
