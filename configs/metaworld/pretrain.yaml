# Stage I + II on MetaWorld MT45 as in the paper: 84x84 corner frames + 8-d proprio, C=10,
# |V|=200, T=10, K=3, 64-d latents, deterministic decoder psi (3 layers, hidden 1024, beta=1), no
# task token (the paper's MetaWorld models have no language input). A GPU run.
# Data: prise-data metaworld --tasks mt45 --demos 100 --obs pixels --workers 8 --out data/metaworld
# Run:  prise fit --config configs/metaworld/pretrain.yaml
config: data_pixels.yaml
experiment: metaworld_pretrain
trainer.max_steps: 100000
trainer.val_check_interval: 5000
trainer.check_val_every_n_epoch: null
trainer.limit_val_batches: 50
checkpoint.every_n_train_steps: 10000
trainer.callbacks:
  - class_path: prise.training.callbacks.code_usage_plot.CodeUsagePlot
  - class_path: prise.training.callbacks.skill_tokenization.SkillTokenization
    init_args: {vocab_size: 200, min_frequency: 5, max_token_length: 20}
model:
  class_path: prise.actions.prise.pretraining.PrisePretraining
  init_args:
    loss_form: authors  # Eq. 4's terms reduced as the authors' code (issue 32)
    network: {encoders: {corner_rgb: drq, proprio: linear}, latent_dim: 64, depth: 4, heads: 8, dropout: 0.1, num_codes: 10, code_dim: 64, decoder: deterministic, decoder_hidden: 1024}
    beta: 1.0
    lr: 0.0001
