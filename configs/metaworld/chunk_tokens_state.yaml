# Another action representation on PRISE's harness (issue 33): FAST, per-dimension bins, FSQ
# (QueST) or residual VQ (VQ-BeT) tokens of H-step action chunks, fitted on the stage-I
# checkpoint's pretraining demos and predicted by an autoregressive decoder over the seed's frozen
# stage-I encoder; each chunk plays open loop. 5 demos of one held-out MetaWorld task, state
# observations, on the CPU protocol of fewshot_state.yaml.
# Run:  prise fit --config configs/metaworld/chunk_tokens_state.yaml --data.init_args.tasks='[hand-insert-v3]' \
#         --model.init_args.representation=fast        # or bins, fsq, rvq
# Re-plan every m steps (receding horizon): --model.init_args.replan_every=m
config: fewshot_state.yaml
experiment: metaworld_chunk_tokens_state
model:
  class_path: prise.policies.chunk_tokens.policy.ChunkTokenPolicy
  init_args:
    pretrained: runs/metaworld_pretrain_state/pretrain-metaworld-mt45-s0/checkpoints/prise_stage1.ckpt
    representation: fast
    horizon: 8  # H: chunks of 8 actions (the windows then carry a_t .. a_{t+7}: data future = H - 1)
    representation_options: {}
    replan_every: null
    sample: false
    width: 128
    depth: 2
    heads: 4
    dropout: 0.0
    lr: 0.0003
data.init_args.future: 7
