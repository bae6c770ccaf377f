"""`prise export --ckpt_path X --out DIR`: a checkpoint's policy as a Hub-ready folder.

The folder holds ``config.json``, ``model.safetensors``, the skill vocabulary and a model card;
`prise eval --pretrained DIR` and ``from_pretrained(DIR)`` load it with no checkpoint, no stage-I
file and no pickle. ``--push_to user/name`` uploads it to the Hugging Face Hub (log in first with
``hf auth login``).

    prise export --ckpt_path runs/.../checkpoints/last.ckpt --out exports/prise-hand-insert
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from prise.cli.argument_parser import PriseArgumentParser


def main(argv: Sequence[str] | None = None) -> int:
    parser = PriseArgumentParser(
        prog="prise export", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--ckpt_path", required=True, type=Path, help="a checkpoint written by `prise fit`")
    parser.add_argument("--out", required=True, type=Path, help="the folder to make (must not exist)")
    parser.add_argument("--push_to", help="also upload the folder to this Hub model repo (user/name)")
    parser.add_argument("--private", action="store_true", help="make the Hub repo private")
    args = parser.parse_args(argv)
    from prise.policies.pretrained_folder import PretrainedFolderError, export_checkpoint, push_to_hub

    try:
        out = export_checkpoint(args.ckpt_path, args.out)
    except (FileNotFoundError, FileExistsError, ValueError, TypeError, PretrainedFolderError) as err:
        print(f"prise: error: {err}", file=sys.stderr)
        return 1
    print(f"written: {out}")
    if args.push_to:
        try:
            print(f"pushed: {push_to_hub(out, args.push_to, args.private)}")
        except Exception as err:  # the Hub's errors (login, network, permissions) are many types
            print(f"prise: error: --push_to {args.push_to}: {type(err).__name__}: {err}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
