"""What a training step of the chunk representations' token decoder costs, by decoder size.

The token policies of issue 33 train only their autoregressive decoder (`nn/token_sequence_decoder.py`;
the frozen encoder's latents and the chunk tokens come from `ChunkStepTables`), so this is their
training step: the teacher-forced `loss`, backward and an Adam step on a batch of latents and
token sequences of each representation's shape. Sequence lengths are the longest a batch holds
(training cuts a batch to its longest): FAST's 20 is the longest chunk measured on MT45 (seed 0's
fit, H = 8; docs/REPRESENTATIONS.md), bins' 32 is H x A, FSQ's and RVQ's 2 their codes per chunk.
The decoder sizes are the `token_decoder` choice's values (`prise-study cpu_representations
--choose token_decoder`). Prints JSON; with ``--out`` also writes it there.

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

# (representation, vocabulary, tokens in a batch's longest sequence)
SHAPES = (("fast", 1024, 20), ("bins", 256, 32), ("fsq", 1000, 2), ("rvq", 32, 2))  # their defaults
SIZES = ((64, 1), (128, 2))  # width x depth
LATENT = 64  # the CPU stage I's latent width


def step_seconds(
    vocab: int, tokens: int, width: int, depth: int, batch: int, steps: int, warmup: int
) -> float:
    """Mean wall seconds of one teacher-forced training step (after ``warmup`` untimed ones)."""
    torch.manual_seed(0)
    decoder = TokenSequenceDecoder(LATENT, vocab, max(tokens, 1), width, depth, heads=4)
    optimizer = torch.optim.Adam(decoder.parameters(), lr=3e-4)
    z = torch.randn(batch, LATENT)
    targets = torch.randint(0, vocab, (batch, tokens))
    lengths = torch.randint(1, tokens + 1, (batch,))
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
    for name, vocab, tokens in SHAPES:
        for width, depth in SIZES:
            s = step_seconds(vocab, tokens, width, depth, args.batch, args.steps, args.warmup)
            rows.append(
                {
                    "representation": name,
                    "vocab_size": vocab,
                    "tokens": tokens,
                    "decoder": f"{width}x{depth}",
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
