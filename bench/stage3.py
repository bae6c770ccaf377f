"""Stage-III few-shot training speed: a state-based MetaWorld 5-shot step before and after the two
exact shortcuts (cached latents; the decoder run once per code, not once per token).

- ``before``: observation windows from the DataLoader, re-encoded by the frozen encoder every
  step, and psi evaluated for every token of the vocabulary at each of the K steps;
- ``after``: the default, ``z_t`` cached once per run and psi evaluated once per code.

The stage-I network is the CPU state config's (latent 64, 2 layers, C = 10, decoder hidden 128),
randomly initialized (speed does not depend on the weights), with a |V| = 200 vocabulary trained
on its own codes; 5 scripted demos of one task are generated into a temporary folder. Both runs
go through a Lightning Trainer (fit, batch 128, no logger or checkpoints).

Prints JSON: ``steps_per_s`` before and after, their ``speedup``, and the projected minutes of a
30,000-step run for each (training only; see docs/PERFORMANCE.md for a full run with evaluations).

    python bench/stage3.py [--steps 300] [--batch 128] [--task stick-pull-v3]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

from prise.actions.prise.network import NetworkSpec
from prise.actions.prise.pretraining import build_prise_model
from prise.actions.skill_tokenizer import SkillTokenizer
from prise.data.datamodule import DemoDataModule
from prise.policies.prise.skill_policy import SkillPolicy
from prise.policies.prise.token_decoder_loss import per_token_decoder_loss
from prise.sources.metaworld import GenerationConfig, generate
from step_timer import StepTimer, bare_trainer

NETWORK = NetworkSpec(
    encoders={"state": "mlp"}, latent_dim=64, depth=2, heads=4, dropout=0.0, code_dim=32, decoder_hidden=128
)


class PerTokenSkillPolicy(SkillPolicy):
    """The implementation before the shortcuts: psi evaluated once per token and step."""

    def ft_decoder_loss(
        self, z: torch.Tensor, logits: torch.Tensor, actions: torch.Tensor, valid: torch.Tensor
    ) -> torch.Tensor:
        quantizer = self.actions.quantizer
        codebook = quantizer.embed(torch.arange(quantizer.num_codes, device=z.device))
        per_token = per_token_decoder_loss(
            self.actions.decoder.loss,
            codebook,
            z,
            actions,
            valid,
            self.codes_table,
            self.token_lengths,
            self.hparams.horizon,
        )
        return (torch.softmax(logits.float(), -1) * per_token * self.decoder_weight).sum(-1).mean()


def stage1_record(dm: DemoDataModule) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """A random stage-I network for the data, and a |V| = 200 vocabulary."""
    torch.manual_seed(0)
    model = build_prise_model(NETWORK, dm.data_spec).eval()
    rng = np.random.default_rng(0)  # code runs of random lengths: BPE then fills |V| = 200
    corpus = [np.repeat(rng.integers(0, NETWORK.num_codes, 60), rng.integers(1, 8, 60)) for _ in range(300)]
    vocab = SkillTokenizer.train(corpus, NETWORK.num_codes, 200, 5, 20).to_dict()
    record = {
        "path": "bench",
        "network": NETWORK.to_dict(),
        "data_spec": dm.data_spec,
        "beta": 1.0,
        "vocabulary": vocab,
        "global_step": 0,
    }
    return record, model.state_dict()


def rate(
    cls: type[SkillPolicy], data: Path, task: str, batch: int, steps: int, warmup: int, cache: bool
) -> dict[str, float]:
    dm = DemoDataModule(
        data,
        [task],
        history=10,
        future=3,
        obs_keys={"state": "state"},
        batch_size=batch,
        val_fraction=0.0,
        shift_pad=0,
        task_embedding="none",
        max_demos_per_task=5,
    )
    dm.setup()
    record, weights = stage1_record(dm)
    policy = cls(stage1=record, mode="fewshot", cache_latents=cache, lr=3e-4)
    encoder = ("obs_encoder.", "transformer.")  # G's weights; the rest are the representation's
    policy.encoder.load_state_dict({k: v for k, v in weights.items() if k.startswith(encoder)})
    policy.actions.load_state_dict(
        {k: v for k, v in weights.items() if k.startswith(("action_encoder.", "quantizer.", "decoder."))}
    )
    timer = StepTimer(warmup)
    trainer = bare_trainer(warmup + steps, timer, log_every_n_steps=50)
    trainer.fit(policy, datamodule=dm)
    per_s = steps / timer.seconds
    return {
        "steps_per_s": round(per_s, 1),
        "minutes_per_30k_steps": round(30_000 / per_s / 60, 1),
        "vocab_size": len(policy.tokenizer),
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=300, help="timed steps per measurement")
    parser.add_argument("--warmup", type=int, default=20, help="untimed steps first")
    parser.add_argument("--batch", type=int, default=128)
    parser.add_argument("--task", default="stick-pull-v3")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        generate([args.task], tmp, GenerationConfig(demos=5, obs="state"))
        before = rate(
            PerTokenSkillPolicy, Path(tmp), args.task, args.batch, args.steps // 3, args.warmup, False
        )
        after = rate(SkillPolicy, Path(tmp), args.task, args.batch, args.steps, args.warmup, True)
    result = {
        "threads": torch.get_num_threads(),
        "batch": args.batch,
        "before": before,
        "after": after,
        "speedup": round(after["steps_per_s"] / before["steps_per_s"], 1),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
