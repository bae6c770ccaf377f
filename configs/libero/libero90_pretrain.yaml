# Stage I + II on LIBERO-90: ResNet-T encoders with FiLM on the task embedding, GMM decoder
# (5 modes, hidden 1024, beta=0.01), 64-d latents as the authors' code, C=10, |V|=200, T=10, K=3.
# Run:  prise fit --config configs/libero/libero90_pretrain.yaml --trainer.devices=8 --trainer.strategy=ddp
config: data.yaml
experiment: libero90_pretrain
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
    network: {encoders: {agentview_rgb: resnet_film, eye_in_hand_rgb: resnet_film, proprio: linear}, latent_dim: 64, depth: 4, heads: 8, dropout: 0.1, num_codes: 10, code_dim: 64, decoder: gmm, decoder_hidden: 1024, gmm_modes: 5}
    beta: 0.01
    lr: 0.0001
