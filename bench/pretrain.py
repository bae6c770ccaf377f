"""Lightning overhead of stage-I pretraining: the MetaWorld pixel model (84x84 corner frames +
8-d proprio, T=10, K=3, batch 64), trained once through a Lightning Trainer and once in a bare
PyTorch loop, in the same process, on the same in-memory batches, in fp32 and in bf16-mixed.

Prints JSON per precision: ``lightning_samples_per_s``, ``bare_samples_per_s`` and their ``ratio``
(target >= 0.9).

    python bench/pretrain.py [--steps 12] [--warmup 3] [--batch 64]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import time
from typing import Any

import torch
from torch.utils.data import DataLoader, Dataset

from prise.actions.prise.network import NetworkSpec
from prise.actions.prise.pretraining import PrisePretraining
from step_timer import StepTimer, bare_trainer

HISTORY, FUTURE = 10, 3
SPEC = {
    "obs_shapes": {"corner_rgb": [84, 84, 3], "proprio": [8]},
    "action_dim": 4,
    "task_emb_dim": 384,
    "history": HISTORY,
    "future": FUTURE,
    "tasks": ["bench"],
}


class RepeatedBatches(Dataset):
    """``n`` copies of one collated batch: the loop, not the data, is measured."""

    def __init__(self, batch: int, n: int) -> None:
        g = torch.Generator().manual_seed(0)
        steps = HISTORY + FUTURE
        self.batch = {
            "obs": {
                "corner_rgb": torch.randint(
                    0, 256, (batch, steps, 84, 84, 3), dtype=torch.uint8, generator=g
                ),
                "proprio": torch.randn(batch, steps, 8, generator=g),
            },
            "actions": torch.rand(batch, FUTURE + 1, 4, generator=g) * 2 - 1,
            "valid": torch.ones(batch, FUTURE + 1, dtype=torch.bool),
            "task_emb": torch.randn(batch, 384, generator=g),
        }
        self.n = n

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> dict[str, Any]:
        return self.batch


def loader(batch: int, n: int) -> DataLoader:
    return DataLoader(RepeatedBatches(batch, n), batch_size=None, shuffle=False)


def model() -> PrisePretraining:
    torch.manual_seed(0)
    return PrisePretraining(
        NetworkSpec(encoders={"corner_rgb": "drq", "proprio": "mlp"}, decoder_hidden=256), data_spec=SPEC
    )


def lightning_rate(precision: str, batch: int, steps: int, warmup: int) -> float:
    timer = StepTimer(warmup)
    trainer = bare_trainer(warmup + steps, timer, precision=precision)
    trainer.fit(model(), train_dataloaders=loader(batch, warmup + steps))
    return batch * steps / timer.seconds


def bare_rate(precision: str, batch: int, steps: int, warmup: int) -> float:
    lit = model()
    net = lit.model
    assert net is not None
    net.train()
    opt = lit.configure_optimizers()
    autocast = (
        torch.autocast("cpu", dtype=torch.bfloat16) if precision == "bf16-mixed" else contextlib.nullcontext()
    )
    start = 0.0
    for i, b in enumerate(loader(batch, warmup + steps)):
        if i == warmup:
            start = time.perf_counter()
        with autocast:
            out = net.pretrain_losses(b)
            loss = out["loss_dyn"] + lit.hparams.beta * out["loss_act_decode"] + out["loss_vq"]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return batch * steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=12, help="timed steps per measurement")
    parser.add_argument("--warmup", type=int, default=3, help="untimed steps first")
    parser.add_argument("--batch", type=int, default=64)
    args = parser.parse_args()
    result: dict[str, Any] = {"threads": torch.get_num_threads(), "batch": args.batch}
    for precision in ("32-true", "bf16-mixed"):
        bare = bare_rate(precision, args.batch, args.steps, args.warmup)
        lit = lightning_rate(precision, args.batch, args.steps, args.warmup)
        result[precision] = {
            "lightning_samples_per_s": round(lit, 1),
            "bare_samples_per_s": round(bare, 1),
            "ratio": round(lit / bare, 3),
        }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
