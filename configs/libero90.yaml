# PRISE on LIBERO-90, the design card's command: stage I + II (action quantization, then BPE into
# skill tokens) on the 90 tasks' demos, the paper's sizes, on GPUs. It is
# configs/libero/libero90_pretrain.yaml as it stands; the other LIBERO experiments (multitask
# stage III, LIBERO-LONG 5-shot, BC, ACT) are beside it in configs/libero/.
# Run:  prise fit --config configs/libero90.yaml --trainer.devices=8 --trainer.strategy=ddp
config: libero/libero90_pretrain.yaml
