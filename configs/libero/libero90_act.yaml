# ACT multitask on LIBERO-90 (paper: 47.7%), the protocol of libero90_multitask.yaml (20 rollouts per
# task in the LIBERO simulator). ACT's own ResNet-T + FiLM encoders, trained; ACT pretrained: add
# --model.init_args.pretrained=<the stage-I checkpoint of libero90_pretrain.yaml>. A multi-GPU run:
#   prise fit --config configs/libero/libero90_act.yaml --trainer.devices=8 --trainer.strategy=ddp
config: libero90_multitask.yaml
experiment: libero90_act
model:
  class_path: prise.policies.act.policy.ActPolicy
  init_args:
    freeze_encoder: true  # ACT pretrained keeps the stage-I encoder frozen, as the paper (issue 32)
    pretrained: null
    network: {encoders: {agentview_rgb: resnet_film, eye_in_hand_rgb: resnet_film, proprio: linear}, latent_dim: 64, depth: 4, heads: 8, dropout: 0.1}
    chunk_size: 8  # the k the PRISE paper states for its ACT baseline (this config used 10 before)
    hidden_dim: 256
    encoder_layers: 4
    decoder_layers: 1
    heads: 8
    kl_weight: 10.0
    lr: 0.0001
data.init_args.future: 7
