"""Does a learned chunk representation need its decoder fine-tuned on a new task? (issue 33)

FSQ and RVQ are fitted on the pretraining tasks' chunks and decoded on the state z_t. This check
takes a few-shot run's checkpoint (its frozen encoder and fitted representation), encodes a held-
out task's demos into their own tokens and measures the L1 per action dimension of decoding them on
the demos' latents, before and after fine-tuning only the representation's `finetuned_parameters`
(FSQ's decoder, RVQ's offset head) on the file's first 5 demos (a stand-in for a run's 5): what the
policy's ``loss_ft_decoder`` trains. The task's other demos are never trained on. It measures the
representation, not a policy: the tokens are the demos' own.
Prints JSON; with ``--out`` also writes it there.

    python bench/decoder_finetune.py --ckpt runs/.../fsq-metaworld-box-close-s1/checkpoints/last.ckpt \
        --demos data/metaworld_state/box-close-v3_demo.hdf5
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from prise.core.atomic_write import write_text_atomic
from prise.data.demo_reader import DemoReader
from prise.eval.provenance import code_version, cpu_model
from prise.policies.chunk_tokens.step_tables import episode_chunks
from prise.policies.loading import load_policy


def _chunks(policy: torch.nn.Module, reader: DemoReader, episodes: range, stride: int):
    h, chunks, latents = policy.hparams.horizon, [], []
    with torch.no_grad():
        for e in episodes:
            ep = reader.episode(e)
            chunks.append(episode_chunks(np.asarray(ep["actions"], dtype=np.float64), h, stride))
            obs = {k: torch.as_tensor(v).float() for k, v in ep["obs"].items()}
            latents.append(policy.encoder.episode_latents(obs, None)[::stride])
    c = np.concatenate(chunks)
    tokens = torch.as_tensor(policy.actions.encode(c))
    return torch.as_tensor(c, dtype=torch.float32), torch.cat(latents), tokens


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ckpt", required=True, help="a ChunkTokenPolicy checkpoint of FSQ or RVQ")
    parser.add_argument(
        "--demos", required=True, help="the task's demo file (its first --train demos are trained on)"
    )
    parser.add_argument(
        "--train", type=int, default=5, help="demos fine-tuned on (the rest are measured only)"
    )
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--lr", type=float, default=3e-4)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    torch.manual_seed(0)
    torch.set_num_threads(1)
    policy, _ = load_policy(args.ckpt, "cpu")
    rep = policy.actions
    reader = DemoReader(args.demos)
    train = _chunks(policy, reader, range(args.train), 1)
    other = _chunks(policy, reader, range(args.train, reader.num_episodes), policy.hparams.horizon)

    def l1(data: tuple[torch.Tensor, torch.Tensor, torch.Tensor]) -> float:
        chunks, z, tokens = data
        with torch.no_grad():
            return round(float((rep.decode_tokens(tokens, z) - chunks).abs().mean()), 4)

    def first_step(data: tuple[torch.Tensor, torch.Tensor, torch.Tensor]) -> list[float]:
        chunks, z, tokens = data
        with torch.no_grad():
            return [round(float(x), 3) for x in rep.decode_tokens(tokens[:1], z[:1])[0, 0]]

    before = {"train_demos_l1": l1(train), "other_demos_l1": l1(other), "first_action": first_step(train)}
    params = rep.finetuned_parameters()
    for p in params:
        p.requires_grad_(True)
    optim = torch.optim.Adam(params, lr=args.lr)
    chunks, z, tokens = train
    for _ in range(args.steps):
        rows = torch.randint(len(chunks), (128,))
        loss = (rep.decode_tokens(tokens[rows], z[rows]) - chunks[rows]).abs().mean()
        optim.zero_grad()
        loss.backward()
        optim.step()
    after = {"train_demos_l1": l1(train), "other_demos_l1": l1(other), "first_action": first_step(train)}
    result = {
        "checkpoint": args.ckpt,
        "representation": rep.name,
        "demos": args.demos,
        "train_demos": args.train,
        "other_demos": reader.num_episodes - args.train,
        "steps": args.steps,
        "lr": args.lr,
        "demo_first_action": [round(float(x), 3) for x in chunks[0, 0]],
        "frozen": before,
        "fine_tuned": after,
        "code": code_version(),
        "machine": {"cpu": cpu_model()},
    }
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        write_text_atomic(args.out, text + "\n")


if __name__ == "__main__":
    main()
