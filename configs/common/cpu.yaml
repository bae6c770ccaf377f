# A laptop or CI machine: CPU, one process, fp32.
config: logging.yaml
seed_everything: 0
trainer.accelerator: cpu
trainer.devices: 1
trainer.precision: 32-true
trainer.log_every_n_steps: 10
