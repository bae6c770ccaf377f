# The quickstart's data: MetaWorld state demos in data/quickstart (made by `prise-study quickstart`).
config: ../metaworld/data_state.yaml
data.init_args.data_dir: data/quickstart
data.init_args.tasks: [reach-v3, push-v3, pick-place-v3, push-wall-v3, stick-push-v3, pick-out-of-hole-v3, shelf-place-v3, sweep-v3, coffee-push-v3, door-open-v3]
