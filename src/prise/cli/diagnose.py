"""`prise diagnose --ckpt_path RUN/checkpoints/last.ckpt ...`: evidence on why a skill-token
policy succeeds or fails (see `prise.policies.prise.diagnosis`), for one or several few-shot checkpoints.

Per checkpoint: its demos against the pretraining vocabulary (target token lengths, single-code
steps, BPE codes per token), relabel accuracy, decoder error by position within pi's tokens, and
the tokens pi picks in a few rollouts. Writes ``diagnosis.json``, ``diagnosis.md`` and
``diagnosis.png`` to ``--out`` (default, for one checkpoint: ``<run>/diagnosis``), beside an
existing folder rather than into it, and prints the markdown.

    prise diagnose --episodes 20 --out runs/metaworld_cpu/diagnosis-s0 \\
        --ckpt_path runs/metaworld_cpu/fewshot/prise*-s0/checkpoints/last.ckpt
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from prise.cli.argument_parser import PriseArgumentParser
from prise.core.atomic_write import free_path, write_text_atomic
from prise.eval.rollouts import TaskEnvs
from prise.policies.prise.diagnosis_report import diagnose_checkpoint, figure, markdown


def main(argv: Sequence[str] | None = None) -> int:
    parser = PriseArgumentParser(
        prog="prise diagnose", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--ckpt_path",
        nargs="+",
        required=True,
        type=Path,
        help="few-shot SkillPolicy checkpoints written by `prise fit`",
    )
    parser.add_argument(
        "--episodes", type=int, default=10, help="rollout episodes per task (0: none; default: 10)"
    )
    parser.add_argument(
        "--seed", type=int, default=1000, help="evaluation seed (default: 1000, as in training)"
    )
    parser.add_argument("--workers", type=int, default=None, help="env worker processes (default: cores - 1)")
    parser.add_argument(
        "--num_envs", type=int, default=10, help="environments stepped together (default: 10)"
    )
    parser.add_argument("--max_steps", type=int, help="episode step limit (default: the environment's)")
    parser.add_argument(
        "--max_open_loop",
        type=int,
        help="play at most this many codes of a token before re-planning (default: whole token)",
    )
    parser.add_argument("--data_dir", help="where the demos are now (default: as in the checkpoint)")
    parser.add_argument("--max_demos", type=int, help="demos per task to measure (default: as in training)")
    parser.add_argument("--device", default="cpu", help="where the policy runs (default: cpu)")
    parser.add_argument(
        "--out", type=Path, help="output folder (default: <run>/diagnosis for one checkpoint)"
    )
    args = parser.parse_args(argv)
    if args.out is None and len(args.ckpt_path) > 1:
        parser.error("--out is required with several checkpoints")
    out = free_path(args.out or args.ckpt_path[0].parent.parent / "diagnosis")
    command = "prise diagnose " + " ".join(sys.argv[2:] if argv is None else argv)
    envs = TaskEnvs(args.workers) if args.episodes else None
    try:
        rows = [
            diagnose_checkpoint(
                ckpt,
                args.episodes,
                args.seed,
                envs,
                args.num_envs,
                args.max_steps,
                args.max_open_loop,
                args.data_dir,
                args.max_demos,
                args.device,
            )
            for ckpt in args.ckpt_path
        ]
    except (FileNotFoundError, ValueError) as err:
        print(f"prise: error: {err}", file=sys.stderr)
        return 1
    finally:
        if envs is not None:
            envs.close()
    text = markdown(rows, command)
    out.mkdir(parents=True)
    write_text_atomic(out / "diagnosis.json", json.dumps({"command": command, "runs": rows}, indent=1))
    write_text_atomic(out / "diagnosis.md", text)
    figure(rows, out / "diagnosis.png")
    print(text)
    print(f"written to {out}")
    return 0
