"""Re-probe the careless-user cases of docs/RELIABILITY.md through the console tools; print JSON.

Each case runs one command as a user would (a fresh process, the installed console script) in a
scratch folder holding real demo files and a tiny stage-I run, then is judged by what the user
sees and what is left on disk:

- ``clear``: the tool refused (exit code != 0) and its last line is ``prise: error: ...`` naming
  the culprit (the case's ``culprit`` text), with at most 12 lines of output and no traceback;
  for a case that should warn, it ran and printed ``prise: warning: ...`` naming the culprit;
- ``fine``: a case whose right answer is to carry on (a resume, a second run, the same settings
  again) ran to exit code 0, no traceback, nothing of the user's changed;
- ``unclear``: refused, but with a traceback, a long dump, or a last line that does not name it;
- ``silently wrong``: it ran (exit code 0) without a word about the culprit;
- ``data lost``: a file the user made (demos, checkpoints, results, their own files) changed;
- ``broken``: a case that should run (and maybe warn) failed.

The races, full disks and kills are tests through the console tools (bench/reliability_faults.py),
run after the cases and counted with them.

    python bench/reliability_probe.py            # ~12 min on 2 cores
    python bench/reliability_probe.py --keep DIR # keep the scratch folder to look at
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from reliability_faults import run_faults  # noqa: E402
from reliability_scratch import OTHER, ROOT, TASK, fit_argv, prepare, run_tool, user_files  # noqa: E402

MAX_LINES = 12


@dataclass
class Case:
    """One careless input: the command, the text the last line must hold, and what it should do."""

    name: str
    argv: list[str]
    culprit: str
    expect: str = "refuse"  # or "warn": run and warn naming the culprit; "run": carry on correctly
    in_repo: bool = False  # run from the repository's root (prise-study reads configs/ there)


def cases(s: Path) -> list[Case]:
    """The cases, over the scratch folder ``s`` (``s/data``: demos, ``s/stage1.ckpt``, ...)."""
    data, ckpt = s / "data", str(s / "stage1.ckpt")
    bc = lambda *m: fit_argv("bc_state.yaml", data, "--data.init_args.task_embedding=onehot", *m)  # noqa: E731
    pre = lambda *m: fit_argv("pretrain_state.yaml", data, *m)  # noqa: E731
    libero = [
        "prise", "fit", "--config", str(ROOT / "configs" / "libero" / "libero90_bc.yaml"),
        f"--data.init_args.data_dir={s / 'libero'}", "--data.init_args.tasks=[libero_10]",
        "--data.init_args.task_embedding=onehot", "--data.init_args.num_workers=0", "--trainer.max_steps=0",
        "--trainer.callbacks=[]", "--trainer.precision=32-true",
    ]  # fmt: skip
    report_again = [
        "prise-report",
        str(s / "good_results"),
        "--out",
        str(s / "runs" / "report" / "report.md"),
    ]
    few = lambda *m: fit_argv("fewshot_state.yaml", data, f"--model.init_args.pretrained={ckpt}", *m)  # noqa: E731
    return [
        Case(
            "fit: unknown key in a YAML file",
            ["prise", "fit", "--config", str(s / "bad_key.yaml")],
            "nonsense",
        ),
        Case("fit: value of the wrong type", bc("--data.init_args.batch_size=abc"), "batch_size"),
        Case("fit: config file missing", ["prise", "fit", "--config", str(s / "none.yaml")], "none.yaml"),
        Case("fit: batch_size 0", bc("--data.init_args.batch_size=0"), "batch_size"),
        Case("fit: history 0", bc("--data.init_args.history=0"), "history"),
        Case("fit: val_fraction 1.0", bc("--data.init_args.val_fraction=1.0"), "val_fraction"),
        Case("fit: max_steps -5", bc("--trainer.max_steps=-5"), "max_steps"),
        Case("fit: num_workers -1", bc("--data.init_args.num_workers=-1"), "num_workers"),
        Case("fit: data_dir missing", bc(f"--data.init_args.data_dir={s / 'nowhere'}"), "nowhere"),
        Case("fit: task without a file", bc("--data.init_args.tasks=[door-open-v3]"), "door-open-v3"),
        Case("fit: task listed twice", bc(f"--data.init_args.tasks=[{TASK},{TASK}]"), "named twice"),
        Case("fit: two files for one task", bc(f"--data.init_args.data_dir={s / 'twice'}"), "2 demo files"),
        Case("fit: file named for another task", bc(f"--data.init_args.tasks=[{OTHER}]"), "push-v3"),
        Case("fit: not an HDF5 file", bc(f"--data.init_args.data_dir={s / 'junk'}"), "HDF5"),
        Case("fit: NaN in actions", bc(f"--data.init_args.data_dir={s / 'nan'}"), "NaN"),
        Case("fit: action widths differ", bc(f"--data.init_args.data_dir={s / 'wide'}"), "width"),
        Case("fit: unknown model class", bc("--model.class_path=prise.Nope"), "prise.Nope"),
        Case("fit: future 0 with dynamics", pre("--data.init_args.future=0"), "future"),
        Case("fit: vocab_size below num_codes", pre(f"--config={s / 'small_vocab.yaml'}"), "vocab_size"),
        Case("fit: pretrained missing", few(f"--model.init_args.pretrained={s / 'gone.ckpt'}"), "gone.ckpt"),
        Case("fit: pretrained a folder", few(f"--model.init_args.pretrained={s}"), str(s)),
        Case(
            "fit: pretrained not a checkpoint", few(f"--model.init_args.pretrained={s / 'junk.ckpt'}"), "junk"
        ),
        Case("fit: ckpt_path missing", bc(f"--ckpt_path={s / 'gone.ckpt'}"), "gone.ckpt"),
        Case("fit: ckpt_path truncated", bc(f"--ckpt_path={s / 'truncated.ckpt'}"), "truncated.ckpt"),
        Case("fit: MetaWorld max_steps above 500", few(f"--config={s / 'long_eval.yaml'}"), "500"),
        Case(
            "fit: stage I on other observations",
            few(
                f"--data.init_args.data_dir={s / 'pixels'}",
                "--data.init_args.obs_keys={corner_rgb: corner_rgb}",
            ),
            "corner_rgb",
        ),
        Case("eval: checkpoint missing", ["prise", "eval", "--ckpt_path", str(s / "gone.ckpt")], "gone.ckpt"),
        Case("eval: not a checkpoint", ["prise", "eval", "--ckpt_path", str(s / "junk.ckpt")], "junk.ckpt"),
        Case("eval: stage-I checkpoint", ["prise", "eval", "--ckpt_path", ckpt], "PrisePretraining"),
        Case(
            "tokenize: vocab_size 0",
            ["prise", "tokenize", "--ckpt_path", ckpt, "--vocab_size", "0"],
            "vocab_size",
        ),
        Case(
            "tokenize: not a checkpoint",
            ["prise", "tokenize", "--ckpt_path", str(s / "junk.ckpt"), "--vocab_size", "50"],
            "junk.ckpt",
        ),
        Case(
            "tokenize: data_dir moved away",
            [
                "prise",
                "tokenize",
                "--ckpt_path",
                ckpt,
                "--vocab_size",
                "50",
                "--data_dir",
                str(s / "nowhere"),
            ],
            "nowhere",
        ),
        Case(
            "diagnose: stage-I checkpoint",
            ["prise", "diagnose", "--ckpt_path", ckpt, "--episodes", "0"],
            "PrisePretraining",
        ),
        Case(
            "diagnose: checkpoint missing",
            ["prise", "diagnose", "--ckpt_path", str(s / "gone.ckpt")],
            "gone.ckpt",
        ),
        Case(
            "data: unknown task",
            ["prise-data", "metaworld", "--tasks", "fly-v3", "--out", str(s / "new")],
            "fly-v3",
        ),
        Case(
            "data: --out is a file",
            ["prise-data", "metaworld", "--tasks", TASK, "--out", str(s / "junk.ckpt")],
            "--out",
        ),
        Case(
            "data: --demos 0",
            ["prise-data", "metaworld", "--tasks", TASK, "--demos", "0", "--out", str(s / "new")],
            "--demos",
        ),
        Case(
            "data: other settings over a file",
            [
                "prise-data",
                "metaworld",
                "--tasks",
                TASK,
                "--demos",
                "2",
                "--noise",
                "0.1",
                "--out",
                str(data),
            ],
            "noise",
        ),
        Case("data: inspect a missing file", ["prise-data", "inspect", str(s / "gone.hdf5")], "gone.hdf5"),
        Case(
            "data: inspect a file named for another task",
            ["prise-data", "inspect", str(data / f"{OTHER}_demo.hdf5")],
            "push-v3",
        ),
        Case("study: unknown scale", ["prise-study", "huge", "--root", str(s / "study")], "huge"),
        Case("study: run outside the repository", ["prise-study", "quickstart", "--dry_run"], "configs/"),
        Case(
            "eval: --episodes not a number",
            ["prise", "eval", "--ckpt_path", ckpt, "--episodes", "ten"],
            "ten",
        ),
        Case(
            "study: a held-out task to choose on",
            [
                "prise-study",
                "cpu",
                "--choose",
                "act_chunk",
                "--tasks",
                "assembly-v3",
                "--root",
                str(s / "study"),
                "--dry_run",
            ],
            "held-out",
            in_repo=True,
        ),
        Case(
            "study: data_dir a file",
            [
                "prise-study",
                "quickstart",
                "--data_dir",
                str(s / "junk.ckpt"),
                "--root",
                str(s / "study"),
                "--dry_run",
            ],
            "junk.ckpt",
            in_repo=True,
        ),
        Case("report: no results", ["prise-report", str(s / "nowhere")], "nowhere"),
        Case("report: malformed results.json", ["prise-report", str(s / "bad_results")], "results.json"),
        Case("report: impossible success rate", ["prise-report", str(s / "impossible")], "7.5"),
        # the right answer is to run and say so
        Case(
            "fit: num_codes 1 (a collapsed codebook)",
            pre("--model.init_args.network.num_codes=1"),
            "num_codes=1",
            expect="warn",
        ),
        Case(
            "fit: a run name that holds an earlier run",
            pre(f"--trainer.default_root_dir={s / 'runs'}"),
            "holds an earlier run",
            expect="warn",
        ),
        Case("fit: bf16 on the CPU", bc("--trainer.precision=bf16-mixed"), "bf16", expect="warn"),
        Case("fit: a partial LIBERO suite", libero, "1 of libero_10's 10", expect="warn"),
        Case(
            "tokenize: vocab_size far above the corpus",
            ["prise", "tokenize", "--ckpt_path", ckpt, "--vocab_size", "1000000"],
            "vocabulary reached",
            expect="warn",
        ),
        # the right answer is to carry on correctly, nothing lost
        Case(
            "fit: resume a finished stage I (--ckpt_path last)",
            pre(f"--trainer.default_root_dir={s / 'runs'}", "--ckpt_path=last"),
            "",
            expect="run",
        ),
        Case(
            "tokenize: a size made before (written beside)",
            ["prise", "tokenize", "--ckpt_path", ckpt, "--vocab_size", "1000000"],
            "",
            expect="run",
        ),
        Case(
            "data: the same settings again (skipped)",
            ["prise-data", "metaworld", "--tasks", TASK, "--demos", "2", "--out", str(data)],
            "",
            expect="run",
        ),
        *(
            Case(f"report: --out its own report again{when}", report_again, "", expect="run")
            for when in (" (remade)", ", a second time")
        ),
        Case(
            "report: --out a user's file",
            ["prise-report", str(s / "good_results"), "--out", str(s / "notes.md")],
            "notes.md",
        ),
    ]


def judge(case: Case, code: int, said: str, lost: list[str]) -> str:
    """One of clear / fine / unclear / silently wrong / data lost / broken (the module docstring)."""
    if lost:
        return "data lost"
    lines = [line for line in said.splitlines() if line.strip() and not line.startswith("wandb:")]
    if case.expect == "run":
        return "fine" if code == 0 and "Traceback" not in said else "broken"
    if case.expect == "warn":
        if code != 0:
            return "broken"
        said_it = any("prise: warning:" in x and case.culprit in x for x in lines)
        return "clear" if said_it else "silently wrong"
    if code == 0:
        return "silently wrong"
    last = lines[-1] if lines else ""
    good = last.startswith("prise: error:") and case.culprit in last and "Traceback" not in said
    return "clear" if good and len(lines) <= MAX_LINES else "unclear"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--keep", type=Path, help="scratch folder to keep (default: a temporary one)")
    parser.add_argument("--only", help="run the cases whose name holds this text")
    parser.add_argument("--no_faults", action="store_true", help="skip the fault cases (tests, ~5 min)")
    args = parser.parse_args()
    scratch = args.keep or Path(tempfile.mkdtemp(prefix="prise-probe-"))
    scratch.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    if not (scratch / "stage1.ckpt").exists():
        prepare(scratch)
    rows = []
    for case in cases(scratch):
        if args.only and args.only not in case.name:
            continue
        before = user_files(scratch)
        t = time.perf_counter()
        code, said = run_tool(case.argv, ROOT if case.in_repo else scratch)
        after = user_files(scratch)
        lost = sorted(k for k, v in before.items() if after.get(k) != v)
        verdict = judge(case, code, said, lost)
        lines = [x for x in said.splitlines() if x.strip()]
        rows.append(
            {"case": case.name, "verdict": verdict, "exit_code": code, "lines": len(lines),
             "last_line": lines[-1][:300] if lines else "", "lost": lost,
             "seconds": round(time.perf_counter() - t, 1)}
        )  # fmt: skip
        print(f"{verdict:15s} {case.name}: {rows[-1]['last_line'][:150]}", file=sys.stderr, flush=True)
    if not args.no_faults and not args.only:
        for row in run_faults():
            rows.append(row)
            print(f"{row['verdict']:15s} {row['case']}: {row['test']}", file=sys.stderr, flush=True)
    counts = Counter(r["verdict"] for r in rows)
    print(
        json.dumps(
            {"counts": dict(counts), "cases": rows, "seconds": round(time.perf_counter() - start)}, indent=1
        )
    )
    if args.keep is None:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
