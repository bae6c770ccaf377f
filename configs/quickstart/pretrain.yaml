# Quickstart stage I + II: 10 MetaWorld tasks x 20 state demos (12 epochs, ~640 steps), about 3.5
# minutes on 2 CPU cores.
# Part of `make quickstart` (prise-study quickstart); by hand:
#   prise-data metaworld --tasks <the tasks of data.yaml> --demos 20 --obs state --out data/quickstart
#   prise fit --config configs/quickstart/pretrain.yaml
config: data.yaml
experiment: quickstart_pretrain
trainer.max_epochs: 12  # a step budget, not a time budget: the same command gives the same model
trainer.limit_val_batches: 20
trainer.callbacks:
  - class_path: prise.training.callbacks.code_usage_plot.CodeUsagePlot
  - class_path: prise.training.callbacks.skill_tokenization.SkillTokenization
    init_args: {vocab_size: 100, min_frequency: 5, max_token_length: 20}
model:
  class_path: prise.actions.prise.pretraining.PrisePretraining
  init_args:
    loss_form: authors  # Eq. 4's terms reduced as the authors' code (issue 32)
    network: {encoders: {state: mlp}, latent_dim: 64, depth: 2, heads: 4, dropout: 0.0, num_codes: 10, code_dim: 32, decoder: deterministic, decoder_hidden: 128}
    beta: 1.0
    lr: 0.0003
