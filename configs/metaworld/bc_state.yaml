# BC from scratch over raw actions, 5 demos of one held-out MetaWorld task, state observations.
# Run:  prise fit --config configs/metaworld/bc_state.yaml --data.init_args.tasks='[hand-insert-v3]'
# BC pretrained: add
#   --model.init_args.pretrained=runs/metaworld_pretrain_state/pretrain-metaworld-mt45-s0/checkpoints/prise_stage1.ckpt
config: fewshot_state.yaml
experiment: metaworld_bc_state
model:
  class_path: prise.policies.bc.policy.BCPolicy
  init_args:
    pretrained: null
    network: {encoders: {state: mlp}, latent_dim: 64, depth: 2, heads: 4, dropout: 0.0, decoder: deterministic, decoder_hidden: 128}
    lr: 0.0001  # the few-shot budget choice's, as fewshot_state.yaml
