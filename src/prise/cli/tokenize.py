"""`prise tokenize --ckpt_path STAGE1.ckpt --vocab_size N`: stage II on its own.

Builds a skill vocabulary from a finished (or stopped) stage-I checkpoint: encodes the training
trajectories the checkpoint was trained on (its datamodule's settings, saved inside it; the
data folder can be moved with ``--data_dir``), trains BPE, and writes a new checkpoint beside the
given one (``prise_stage1-vocab<N>.ckpt``, never over an existing file) with its vocabulary, plus
``skill_vocabulary-vocab<N>.json`` and its stats in the run folder. A vocabulary-size ablation
is then one stage-I run and one `prise tokenize` per size:

    prise tokenize --ckpt_path runs/.../checkpoints/prise_stage1.ckpt --vocab_size 100
    prise fit --config configs/metaworld/fewshot_state.yaml \\
        --model.init_args.pretrained=runs/.../checkpoints/prise_stage1-vocab100.ckpt
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from prise.cli.argument_parser import PriseArgumentParser
from prise.core.user_warning import warn_user
from prise.training.callbacks.vocabulary_health import health_summary, health_warnings
from prise.training.tokenize_checkpoint import tokenize


def main(argv: Sequence[str] | None = None) -> int:
    parser = PriseArgumentParser(
        prog="prise tokenize", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--ckpt_path", required=True, help="a stage-I checkpoint (PrisePretraining)")
    parser.add_argument(
        "--vocab_size", type=int, required=True, help="|V|, including the C codes (paper: 200)"
    )
    parser.add_argument(
        "--min_frequency", type=int, default=5, help="merge pairs seen this often (default: 5)"
    )
    parser.add_argument(
        "--max_token_length", type=int, default=20, help="longest token in codes (default: 20)"
    )
    parser.add_argument(
        "--data_dir", help="where the pretraining demos are now (default: as in the checkpoint)"
    )
    parser.add_argument(
        "--out", help="the new checkpoint's path (default: prise_stage1-vocab<N>.ckpt beside it)"
    )
    parser.add_argument("--device", default="cpu", help="where to encode the trajectories (default: cpu)")
    args = parser.parse_args(argv)
    try:
        target, stats = tokenize(
            args.ckpt_path,
            args.vocab_size,
            args.min_frequency,
            args.max_token_length,
            args.data_dir,
            args.out,
            args.device,
        )
    except (FileNotFoundError, ValueError) as err:
        print(f"prise: error: {err}", file=sys.stderr)
        return 1
    print(
        f"{stats['vocab_size']} tokens (longest {stats['max_token_length']} codes), "
        f"{stats['compression_ratio']:.2f} codes per token -> {target}"
    )
    print(health_summary(stats, args.vocab_size))
    for warning in health_warnings(stats, args.vocab_size):
        warn_user(warning)  # e.g. --vocab_size 1000000 on a corpus that holds a few hundred tokens
    return 0
