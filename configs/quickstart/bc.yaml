# Quickstart 5-shot BC from scratch on one held-out task (30 epochs, rollouts at epochs 15 and 30).
# Part of `make quickstart`; by hand: prise fit --config configs/quickstart/bc.yaml
config: fewshot.yaml
experiment: quickstart_fewshot
model:
  class_path: prise.policies.bc.policy.BCPolicy
  init_args:
    pretrained: null
    network: {encoders: {state: mlp}, latent_dim: 64, depth: 2, heads: 4, dropout: 0.0, decoder: deterministic, decoder_hidden: 128}
    lr: 0.0003
