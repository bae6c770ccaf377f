# PRISE 5-shot on LIBERO-LONG (LIBERO-10), the first 8 tasks as in the paper (PRISE 52.7%): the
# LIBERO-90 stage-I checkpoint, 5 demos per task, cross-entropy + decoder fine-tuning, rollouts
# in the LIBERO simulator. LIBERO-10 files: data/libero/libero_10/ (LIBERO's download).
#   prise fit --config configs/libero/libero10_fewshot.yaml
config: libero90_multitask.yaml
experiment: libero10_fewshot
trainer.max_epochs: 100
model.init_args.mode: fewshot
data.init_args.tasks:
  - LIVING_ROOM_SCENE2_put_both_the_alphabet_soup_and_the_tomato_sauce_in_the_basket
  - LIVING_ROOM_SCENE2_put_both_the_cream_cheese_box_and_the_butter_in_the_basket
  - KITCHEN_SCENE3_turn_on_the_stove_and_put_the_moka_pot_on_it
  - KITCHEN_SCENE4_put_the_black_bowl_in_the_bottom_drawer_of_the_cabinet_and_close_it
  - LIVING_ROOM_SCENE5_put_the_white_mug_on_the_left_plate_and_put_the_yellow_and_white_mug_on_the_right_plate
  - STUDY_SCENE1_pick_up_the_book_and_place_it_in_the_back_compartment_of_the_caddy
  - LIVING_ROOM_SCENE6_put_the_white_mug_on_the_plate_and_put_the_chocolate_pudding_to_the_right_of_the_plate
  - LIVING_ROOM_SCENE1_put_both_the_alphabet_soup_and_the_cream_cheese_box_in_the_basket
data.init_args.max_demos_per_task: 5
data.init_args.val_fraction: 0.0
