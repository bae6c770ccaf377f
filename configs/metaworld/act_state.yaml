# ACT (Zhao et al., 2023), the paper's strongest baseline, 5 demos of one held-out MetaWorld task,
# state observations, 2 CPU cores, on the CPU protocol of fewshot_state.yaml. Chunks of k = 10
# actions (the windows then carry a_t .. a_{t+9}: data future = k - 1), temporal ensembling at
# rollout (m = 0.01), KL weight 10, CVAE style 32-d, as ACT; transformer sizes for CPU.
# Run:  prise fit --config configs/metaworld/act_state.yaml --data.init_args.tasks='[hand-insert-v3]'
# ACT pretrained (PRISE's stage-I encoder, fine-tuned; add freeze_encoder=true to freeze it):
#   --model.init_args.pretrained=runs/metaworld_pretrain_state/pretrain-metaworld-mt45-s0/checkpoints/prise_stage1.ckpt
# Another k:  --model.init_args.chunk_size=5 --data.init_args.future=4
config: fewshot_state.yaml
experiment: metaworld_act_state
model:
  class_path: prise.lit.act_policy.ActPolicy
  init_args:
    pretrained: null
    network: {encoders: {state: mlp}, latent_dim: 64, depth: 2, heads: 4, dropout: 0.0}
    chunk_size: 10
    hidden_dim: 64
    style_dim: 32
    encoder_layers: 2
    decoder_layers: 1
    heads: 4
    kl_weight: 10.0
    temporal_ensemble: true
    lr: 0.0003
data.init_args.future: 9
