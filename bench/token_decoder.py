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

    python bench/token_decoder.py --threads 1 --out results/bench/token-decoder-DATE.json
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


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--batch", type=int, default=128, help="the CPU few-shot config's batch")
    parser.add_argument("--steps", type=int, default=20, help="timed steps per measurement")
    parser.add_argument("--warmup", type=int, default=3, help="untimed steps first")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    parser.add_argument("--out", type=Path, help="also write the JSON here (refuses an existing file)")
    args = parser.parse_args()
    if args.out is not None and args.out.exists():
        parser.error(f"--out {args.out}: exists; name another file")
    if args.threads:
        torch.set_num_threads(args.threads)
    rows = []
    for name, vocab, tokens, varies in SHAPES:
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
        "batch": args.batch,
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
