# ACT on one held-out MetaWorld task, pixels + proprio, the paper's few-shot protocol (fewshot.yaml).
# A GPU run. ACT pretrained: add --model.init_args.pretrained=<the stage-I checkpoint of pretrain.yaml>.
# Run:  prise fit --config configs/metaworld/act.yaml --data.init_args.tasks='[hand-insert-v3]'
config: fewshot.yaml
experiment: metaworld_act
model:
  class_path: prise.policies.act.policy.ActPolicy
  init_args:
    freeze_encoder: true  # ACT pretrained keeps the stage-I encoder frozen, as the paper (issue 32)
    pretrained: null
    network: {encoders: {corner_rgb: drq, proprio: linear}, latent_dim: 64, depth: 4, heads: 8, dropout: 0.1}
    chunk_size: 8  # the k the PRISE paper states for its ACT baseline (this config used 10 before)
    hidden_dim: 256
    encoder_layers: 4
    decoder_layers: 1
    heads: 8
    kl_weight: 10.0
    lr: 0.0001
data.init_args.future: 7
