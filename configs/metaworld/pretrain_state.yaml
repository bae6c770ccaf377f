# Stage I + II on MetaWorld MT45 with state observations, sized for 2 CPU cores (~45 min).
# Data: prise-data metaworld --tasks mt45 --demos 100 --obs state --out data/metaworld_state
# Run:  prise fit --config configs/metaworld/pretrain_state.yaml
config: data_state.yaml
experiment: metaworld_pretrain_state
# The budget (issue 32): 7 epochs (~8,700 steps) is the ~45-minute cap of one pretraining on 2
# cores; the rule keeps the epoch of seed 0's lowest validation loss within it (on the MT45 demos
# held out of training, never on held-out tasks: `prise.experiments.stage1_budget`; the curve is in
# docs/results.md). A step budget, not max_time, keeps runs reproducible. (Before: 3 epochs.)
trainer.max_epochs: 7
trainer.log_every_n_steps: 25
trainer.limit_val_batches: 20
trainer.callbacks:
  - class_path: prise.training.callbacks.code_usage_plot.CodeUsagePlot
  - class_path: prise.training.callbacks.skill_tokenization.SkillTokenization
    init_args: {vocab_size: 200, min_frequency: 5, max_token_length: 20}
model:
  class_path: prise.actions.prise.pretraining.PrisePretraining
  init_args:
    loss_form: authors  # Eq. 4's terms reduced as the authors' code (issue 32)
    network: {encoders: {state: mlp}, latent_dim: 64, depth: 2, heads: 4, dropout: 0.0, num_codes: 10, code_dim: 32, decoder: deterministic, decoder_hidden: 128}
    beta: 1.0
    lr: 0.0003
