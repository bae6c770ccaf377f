# One GPU (add --trainer.devices=8 --trainer.strategy=ddp for more), bf16 autocast.
config: logging.yaml
seed_everything: 0
trainer.accelerator: auto
trainer.devices: 1
trainer.precision: bf16-mixed
trainer.log_every_n_steps: 50
