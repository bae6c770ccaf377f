# ACT (Zhao et al., 2023), the paper's strongest baseline, 5 demos of one held-out MetaWorld task,
# state observations, 2 CPU cores, on the CPU protocol of fewshot_state.yaml. Chunks of k = 8
# actions (the windows then carry a_t .. a_{t+7}: data future = k - 1), temporal ensembling at
# rollout (m = 0.01), KL weight 10, CVAE style 32-d, as ACT; transformer sizes for CPU.
# Run:  prise fit --config configs/metaworld/act_state.yaml --data.init_args.tasks='[hand-insert-v3]'
# ACT pretrained (PRISE's stage-I encoder, frozen as the paper's; freeze_encoder=false fine-tunes it):
#   --model.init_args.pretrained=runs/metaworld_pretrain_state/pretrain-metaworld-mt45-s0/checkpoints/prise_stage1.ckpt
# k = 8 is `prise-study cpu --choose act_chunk`'s pick on two MT45 tasks' validation demos (lowest
# val/first_action_l1 of k in {3, 5, 8, 10, 15}: results/cpu/choices/act_chunk.md), never on
# held-out success; it is also the k the paper states. `--ablation act_chunk` reads it from here
# (its k = 8 runs are the table's).  Another k:
#   --model.init_args.chunk_size=10 --data.init_args.future=9
config: fewshot_state.yaml
experiment: metaworld_act_state
model:
  class_path: prise.policies.act.policy.ActPolicy
  init_args:
    freeze_encoder: true  # ACT pretrained keeps the stage-I encoder frozen, as the paper (issue 32)
    pretrained: null
    network: {encoders: {state: mlp}, latent_dim: 64, depth: 2, heads: 4, dropout: 0.0}
    chunk_size: 8
    hidden_dim: 64
    style_dim: 32
    encoder_layers: 2
    decoder_layers: 1
    heads: 4
    kl_weight: 10.0
    temporal_ensemble: true
    lr: 0.0001  # the few-shot budget choice's, as fewshot_state.yaml
data.init_args.future: 7
