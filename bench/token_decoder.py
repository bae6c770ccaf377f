"""What a training step of the chunk representations' token decoder costs, by decoder size.

The token policies of issue 33 train only their autoregressive decoder (`nn/token_sequence_decoder.py`;
the frozen encoder's latents and the chunk tokens come from `ChunkStepTables`), so this is their
training step: the teacher-forced `loss`, backward and an Adam step on a batch of latents and
token sequences of each representation's shape. Only FAST's sequences vary in length: drawn
uniformly from 1 to 20 tokens with one row at 20, the longest chunk measured on MT45 (seed 0's fit,
H = 8; docs/REPRESENTATIONS.md; real FAST chunks average ~7, so this is the heavier case). Bins
always give H x A = 32 tokens, FSQ and RVQ their 2 codes per chunk. The decoder sizes are the
`token_decoder` choice's values (`prise-study cpu_representations --choose token_decoder`), each
timed with the loss's rows in one padded batch and in the decoder's default length buckets
(`TokenSequenceDecoder(length_buckets=)`). Prints JSON; with ``--out`` also writes it there.

With ``--generate`` it times a rollout's plan instead: `generate` for ``--envs`` latents, every row
run to its representation's longest sequence (the end token suppressed), on the KV cache and by a
full pass per token (``use_cache=False``), at the chosen decoder size.

    python bench/token_decoder.py --threads 1 --out results/bench/token-decoder-DATE.json
    python bench/token_decoder.py --threads 1 --generate --out results/bench/token-plan-DATE.json
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import torch

from prise.core.atomic_write import write_text_atomic
from prise.eval.provenance import code_version, cpu_model
from prise.nn.token_sequence_decoder import TokenSequenceDecoder

# (representation, vocabulary, tokens in a batch's longest sequence, whether lengths vary)
SHAPES = (("fast", 1024, 20, True), ("bins", 256, 32, False), ("fsq", 1000, 2, False), ("rvq", 32, 2, False))
SIZES = ((64, 1), (128, 2))  # width x depth
BUCKETS = (1, 4)  # one padded batch; the decoder's default
LATENT = 64  # the CPU stage I's latent width
PLAN_SIZE = (128, 2)  # the `token_decoder` choice (results/cpu/choices/token_decoder.md)


def step_seconds(
    vocab: int,
    tokens: int,
    varies: bool,
    width: int,
    depth: int,
    buckets: int,
    batch: int,
    steps: int,
    warmup: int,
) -> float:
    """Mean wall seconds of one teacher-forced training step (after ``warmup`` untimed ones)."""
    torch.manual_seed(0)
    decoder = TokenSequenceDecoder(
        LATENT, vocab, max(tokens, 1), width, depth, heads=4, length_buckets=buckets
    )
    optimizer = torch.optim.Adam(decoder.parameters(), lr=3e-4)
    z = torch.randn(batch, LATENT)
    targets = torch.randint(0, vocab, (batch, tokens))
    lengths = torch.randint(1, tokens + 1, (batch,)) if varies else torch.full((batch,), tokens)
    lengths[0] = tokens  # the batch's longest
    for i in range(warmup + steps):
        if i == warmup:
            start = time.perf_counter()
        loss = decoder.loss(z, targets, lengths)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return (time.perf_counter() - start) / steps


def plan_seconds(vocab: int, tokens: int, envs: int, cached: bool, plans: int, warmup: int) -> float:
    """Mean wall seconds of one plan: `generate` of ``tokens`` tokens for ``envs`` latents at the
    chosen 128x2 decoder (`PLAN_SIZE`), the end token suppressed so every row runs to the cap."""
    torch.manual_seed(0)
    decoder = TokenSequenceDecoder(LATENT, vocab, max(tokens, 1), *PLAN_SIZE, heads=4).eval()
    with torch.no_grad():
        decoder.out.bias[decoder.eos] = -1e4
    z = torch.randn(envs, LATENT)
    for i in range(warmup + plans):
        if i == warmup:
            start = time.perf_counter()
        sequences = decoder.generate(z, use_cache=cached)
    assert all(len(seq) == tokens for seq in sequences)
    return (time.perf_counter() - start) / plans


def plan_rows(envs: int, plans: int, warmup: int) -> list[dict[str, object]]:
    """`plan_seconds` of every shape, cached and full-pass."""
    rows = []
    for name, vocab, tokens, _ in SHAPES:
        for cached in (False, True):
            s = plan_seconds(vocab, tokens, envs, cached, plans, warmup)
            rows.append(
                {
                    "representation": name,
                    "vocab_size": vocab,
                    "tokens": tokens,
                    "decoder": "x".join(map(str, PLAN_SIZE)),
                    "envs": envs,
                    "kv_cache": cached,
                    "ms_per_plan": round(1000 * s, 1),
                }
            )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--batch", type=int, default=128, help="the CPU few-shot config's batch")
    parser.add_argument("--steps", type=int, default=20, help="timed steps per measurement")
    parser.add_argument("--warmup", type=int, default=3, help="untimed steps first")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    parser.add_argument("--out", type=Path, help="also write the JSON here (refuses an existing file)")
    parser.add_argument("--generate", action="store_true", help="time rollout plans, not training steps")
    parser.add_argument("--envs", type=int, default=40, help="latents per plan: the study's episodes")
    args = parser.parse_args()
    if args.out is not None and args.out.exists():
        parser.error(f"--out {args.out}: exists; name another file")
    if args.threads:
        torch.set_num_threads(args.threads)
    rows = plan_rows(args.envs, args.steps, args.warmup) if args.generate else []
    for name, vocab, tokens, varies in () if args.generate else SHAPES:
        for width, depth in SIZES:
            for buckets in BUCKETS if varies else BUCKETS[-1:]:  # equal lengths: nothing to bucket
                s = step_seconds(
                    vocab, tokens, varies, width, depth, buckets, args.batch, args.steps, args.warmup
                )
                rows.append(
                    {
                        "representation": name,
                        "vocab_size": vocab,
                        "tokens": tokens,
                        "decoder": f"{width}x{depth}",
                        "length_buckets": buckets,
                        "ms_per_step": round(1000 * s, 1),
                        "minutes_per_10k_steps": round(10_000 * s / 60, 1),
                    }
                )
    result = {
        "batch": args.envs if args.generate else args.batch,
        "threads": torch.get_num_threads(),
        "cpu": cpu_model(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "code": code_version(),
        "note": "cores may be shared with other work; compare rows of one file, not across files",
        "rows": rows,
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.out is not None:
        write_text_atomic(args.out, text + "\n")  # creates its folder; temp file, then rename


if __name__ == "__main__":
    main()
