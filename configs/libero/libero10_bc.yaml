# BC 5-shot on one LIBERO-LONG task (paper: BC scratch 40.4%, BC pretrained 39.0%), the protocol
# of libero10_fewshot.yaml (one policy per task, 30,000 steps, 40 rollouts every 3,000).
#   prise fit --config configs/libero/libero10_bc.yaml --data.init_args.tasks='[TASK]'
# BC pretrained: add --model.init_args.pretrained=<the stage-I checkpoint of libero90_pretrain.yaml>.
config: libero10_fewshot.yaml
experiment: libero10_bc
model:
  class_path: prise.policies.bc.policy.BCPolicy
  init_args:
    pretrained: null
    network: {encoders: {agentview_rgb: resnet_film, eye_in_hand_rgb: resnet_film, proprio: linear}, latent_dim: 64, depth: 4, heads: 8, dropout: 0.1, decoder: gmm, decoder_hidden: 1024, gmm_modes: 5}
    lr: 0.0001
