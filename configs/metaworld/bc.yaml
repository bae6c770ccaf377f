# BC from scratch over raw actions, 5 demos, pixels + proprio as in the paper. A GPU run.
# Run:  prise fit --config configs/metaworld/bc.yaml --data.init_args.tasks='[hand-insert-v3]'
# BC pretrained: add
#   --model.init_args.pretrained=runs/metaworld_pretrain/pretrain-metaworld-mt45-s0/checkpoints/prise_stage1.ckpt
config: fewshot.yaml
experiment: metaworld_bc
model:
  class_path: prise.policies.bc.policy.BCPolicy
  init_args:
    pretrained: null
    network: {encoders: {corner_rgb: drq, proprio: linear}, latent_dim: 64, depth: 4, heads: 8, dropout: 0.1, decoder: deterministic, decoder_hidden: 1024}
    lr: 0.0001
