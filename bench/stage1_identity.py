"""Did the archived PRISE runs start from the archived stage Is? Re-measure and compare.

Runs archived before results.json named a stage I by its weights name only the checkpoint file's
hash, and that file holds its run folder and optimizer state, which the archive's copy drops
(`prise.study.stage1_archive`); so the report's paired table cannot say from the hashes whether
PRISE and ACT pretrained (whose runs name the weights) read the same stage I. This measures it
another way: each PRISE-family run recorded, at its fit start, the tokens per action step and the
reconstruction L1 of its own 5 demos through its stage I (results.json's ``representation``). The
script rebuilds each run from its archived config.yaml, with the archive's stage I of its seed in
place of the file it read, measures the same two numbers and compares them to the last bit: equal
tokens mean the same encoder and codebook on every demo step, an equal L1 the same decoder psi.

A run that was killed and resumed (``ckpt_path: last`` in its config.yaml) measured the decoder
it had fine-tuned until then, before 6be688b fixed the measurement: its tokens still compare, its
recorded L1 does not, and the re-measured one is the value it should have recorded. Prints JSON;
with ``--out`` also writes it there. Run from a checkout with the demos (``data/metaworld_state``):

    python bench/stage1_identity.py results/cpu --out results/bench/stage1-identity-DATE.json
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
from pathlib import Path

import yaml

from prise.core.atomic_write import write_text_atomic
from prise.eval.provenance import code_version, cpu_model
from prise.eval.stage1_identity import stage1_weights_hash
from prise.study.layout import stage1_file

METHODS = ("prise", "prise_nobpe")
DROPPED = ("ckpt_path", "weights_only")  # `fit`'s own keys, not the CLI's without a subcommand


def measure(config: dict, stage1: Path) -> dict:
    """The representation measurement of a run's ``config`` with ``stage1`` as its stage I."""
    from prise.cli.fit import PriseCLI

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "config.yaml"
        path.write_text(yaml.safe_dump({k: v for k, v in config.items() if k not in DROPPED}))
        cli = PriseCLI(
            run=False,
            args=[
                "--config",
                str(path),
                f"--model.init_args.pretrained={stage1}",
                "--trainer.logger=false",
                "--trainer.callbacks=[]",
                f"--trainer.default_root_dir={tmp}",
            ],
        )
        cli.datamodule.setup("fit")
        return cli.model.measure_representation(cli.datamodule.episodes("train"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("archive", type=Path, help="a scale's archive, e.g. results/cpu")
    parser.add_argument("--methods", nargs="+", default=list(METHODS))
    parser.add_argument("--out", type=Path, help="also write the JSON here")
    args = parser.parse_args()
    rows, stage1s = [], {}
    for results in sorted((args.archive / "fewshot").glob("*/eval/results.json")):
        run, recorded = results.parent.parent, json.loads(results.read_text())
        if recorded["method"] not in args.methods or not recorded.get("representation"):
            continue
        seed, config = int(recorded["seed"]), yaml.safe_load((run / "config.yaml").read_text())
        # the archive's stage I of the seed, under its record's name (a stage I retrained in
        # `<name>-1` is archived as the record's, so the run's own path may name another folder)
        stage1 = stage1_file(args.archive / "pretrain" / f"pretrain-metaworld-mt45-s{seed}")
        stage1s.setdefault(seed, stage1_weights_hash(stage1))
        got, want = measure(config, stage1), recorded["representation"]
        resumed = config.get("ckpt_path") == "last"
        rows.append(
            {
                "run": run.name,
                "seed": seed,
                "resumed": resumed,
                "same_tokens": got["tokens_per_step"] == want["tokens_per_step"]
                and got["steps"] == want["steps"],
                "same_l1": got["reconstruction_l1"] == want["reconstruction_l1"],
                "recorded": want,
                "measured": got,
            }
        )
        print(
            f"{run.name}: tokens {'same' if rows[-1]['same_tokens'] else 'DIFFER'}, "
            f"L1 {'same' if rows[-1]['same_l1'] else 'differs'}{' (resumed)' if resumed else ''}",
            flush=True,
        )
    fresh = [r for r in rows if not r["resumed"]]
    summary = {
        "runs": len(rows),
        "same_tokens": sum(r["same_tokens"] for r in rows),
        "not_resumed": len(fresh),
        "not_resumed_same_l1": sum(r["same_l1"] for r in fresh),
        "resumed": [r["run"] for r in rows if r["resumed"]],
        "stage1_weights": {str(s): h for s, h in sorted(stage1s.items())},
    }
    report = {
        "benchmark": "stage1_identity",
        "archive": str(args.archive),
        "summary": summary,
        "rows": rows,
        "machine": {"cpu": cpu_model(), "python": platform.python_version()},
        "code": code_version(),
    }
    text = json.dumps(report, indent=1)
    print(json.dumps(summary, indent=1))
    if args.out:
        write_text_atomic(args.out, text + "\n")


if __name__ == "__main__":
    main()
