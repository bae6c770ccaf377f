# BC ResNet-T multitask on LIBERO-90 (paper: 16.7%): LIBERO's BC-ResNet-T shape (ResNet-T + FiLM
# encoders on the task embedding, a temporal transformer, a GMM head with 5 modes) trained from
# scratch over raw actions, the protocol of libero90_multitask.yaml (the last checkpoint, 20
# rollouts per task). BC pretrained: add --model.init_args.pretrained=<stage-I checkpoint>.
#   prise fit --config configs/libero/libero90_bc.yaml --trainer.devices=8 --trainer.strategy=ddp
config: libero90_multitask.yaml
experiment: libero90_bc
model:
  class_path: prise.policies.bc.policy.BCPolicy
  init_args:
    pretrained: null
    network: {encoders: {agentview_rgb: resnet_film, eye_in_hand_rgb: resnet_film, proprio: linear}, latent_dim: 64, depth: 4, heads: 8, dropout: 0.1, decoder: gmm, decoder_hidden: 1024, gmm_modes: 5}
    lr: 0.0001
