"""`prise-study`: a whole study of the paper end to end on Snakemake, resumable, then its tables.

A study is a plan of jobs (`prise.experiments.plan`), each skipped when its output is complete:

1. demos: ``prise-data metaworld`` for the pretraining tasks and the held-out tasks;
2. per seed, stage I + II: ``prise fit`` of the pretraining config (every seed pretrains, so the
   seeds cover everything random);
3. per seed, method and held-out task: ``prise fit`` of the method's config with rollouts, from
   that seed's stage-I checkpoint (resumed from ``last.ckpt`` when it was stopped);
4. the report over the runs: ``<root>/report.md`` (an ablation's table: ``<root>/ablations/``).

Scales: ``quickstart`` (a few minutes on 2 CPU cores: 10 pretraining tasks, PRISE vs BC on two
held-out tasks), ``cpu`` (the paper's protocol with state observations, sized for 2 cores),
``paper`` (pixels and the paper's sizes; meant for GPUs) and ``libero`` (both LIBERO protocols).

    prise-study quickstart
    prise-study cpu --seeds 0 1 2 3 --processes 2 --results results/cpu
    prise-study cpu --seeds 0 1 2 3 --dry_run           # every planned job, and why it would run
    prise-study cpu --seeds 0 1 2 3 --status            # Snakemake's summary, or progress while it runs
    prise-study cpu --drain                   # the running study finishes its runs, starts no more
    prise-study cpu --ablation vocab_size --seeds 0 1    # one of the paper's ablations
    prise-study cpu --choose act_chunk                   # ACT's k, on pretraining tasks only
    prise-study cpu_representations --choose token_decoder   # the token decoder of issue 33
    prise-study libero --data_dir data/libero --devices 8
    prise-study cpu --seeds 0 1 2 3 -- --executor slurm --jobs 100   # Snakemake's own options
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path

from prise.cli.argument_parser import PriseArgumentParser
from prise.cli.closed_pipe import stops_quietly_on_closed_pipe
from prise.core.suites import DEMO_SUFFIX
from prise.experiments.ablations import ABLATIONS
from prise.experiments.choices import CHOICES
from prise.experiments.libero import DOWNLOAD_HINT, LIBERO
from prise.experiments.plan import Plan
from prise.experiments.plan_builder import PlanBuilder
from prise.experiments.scales import SCALES, Scale
from prise.study.archive import restore_results
from prise.study.engine import StudyBusy, request_drain, run
from prise.study.layout import DRAINED, drain_file


def build_parser() -> argparse.ArgumentParser:
    parser = PriseArgumentParser(
        prog="prise-study", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "scale",
        choices=[*sorted(SCALES), "libero"],
        help="MetaWorld: quickstart, cpu (state) or paper (pixels); libero: both LIBERO protocols",
    )
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=[0],
        help="seeds: each pretrains once and trains every run (default: 0; the paper: 0 1 2 3)",
    )
    parser.add_argument("--tasks", nargs="+", help="held-out tasks (default: the scale's)")
    parser.add_argument("--methods", nargs="+", help="methods (default: all of the scale's)")
    parser.add_argument("--devices", type=int, default=1, help="devices per run (DDP when > 1)")
    parser.add_argument(
        "--processes",
        type=int,
        default=1,
        help="runs at once, each with its share of the cores as threads (default: 1: one run on all)",
    )
    parser.add_argument(
        "--threads",
        type=int,
        help="torch threads per run (default: the cores / --processes). A CPU run's float rounding "
        "depends on it, so a stage I retrained with another count is another model; fix it to "
        "reproduce an archive, or to leave cores free (--processes 1 --threads 1)",
    )
    parser.add_argument(
        "--ablation",
        choices=sorted(ABLATIONS),
        nargs="+",
        help="the paper's ablations instead of the method table (PRISE; act_chunk: ACT; one plan): "
        + "; ".join(f"{a.name}: {a.about} (values {', '.join(a.values)})" for a in ABLATIONS.values()),
    )
    parser.add_argument(
        "--choose",
        choices=sorted(CHOICES),
        help="pick a tuned setting on pretraining tasks' validation data (never the held-out tasks): "
        + "; ".join(f"{c.ablation.name}: {c.metric} on {', '.join(c.tasks)}" for c in CHOICES.values()),
    )
    parser.add_argument(
        "--values", nargs="+", help="the ablation's (or choice's) values (default: the paper's)"
    )
    parser.add_argument(
        "--data_dir",
        "--data",  # the earlier spelling; every tool spells it --data_dir
        dest="data",
        metavar="DIR",
        help="where the demos are (default: the scale's; libero: data/libero, "
        "holding LIBERO's libero_90/ and libero_10/)",
    )
    parser.add_argument("--root", help="where the runs go (default: the scale's, e.g. runs/metaworld_cpu)")
    parser.add_argument(
        "--results",
        metavar="DIR",
        help="an archive of the study's results and stage Is (no other checkpoint), to commit "
        "(prise.study.archive): restored into the root first (its runs and stage Is count as "
        "finished), each finished run copied into it",
    )
    parser.add_argument(
        "--dry_run",
        "--dry-run",  # Snakemake's spelling, kept as a synonym
        dest="dry_run",
        action="store_true",
        help="list every job that would run and why (Snakemake's -n), start nothing",
    )
    parser.add_argument(
        "--status",
        action="store_true",
        help="Snakemake's summary: every job's output, its state and date, start nothing; while "
        "the study runs, the jobs its run folders show finished, by phase",
    )
    parser.add_argument(
        "--drain",
        action="store_true",
        help="tell the study running in this root to start no new run: the runs it has started "
        "finish (rather than being killed midway and resumed), then it ends with exit status "
        f"{DRAINED}; the next start goes on (use it before a session or a machine's lease ends)",
    )
    parser.epilog = "Options after -- go to Snakemake as they are (--executor slurm, --jobs N, ...)."
    return parser


def plan_of(args: argparse.Namespace, cwd: Path) -> Plan:
    """The study the arguments name, as a plan (its jobs, root and archive)."""
    scale: Scale = LIBERO if args.scale == "libero" else SCALES[args.scale]
    scale = dataclasses.replace(scale, data_dir=args.data or scale.data_dir, root=args.root or scale.root)
    builder = PlanBuilder(scale, args.seeds, args.tasks, args.methods, cwd)
    if args.ablation and args.choose:
        raise ValueError("--ablation and --choose are separate studies: give one")
    if args.values and not (args.ablation or args.choose):
        raise ValueError("--values needs --ablation or --choose")
    if args.ablation and args.values and len(args.ablation) > 1:
        raise ValueError(f"--values belongs to one ablation; --ablation names {len(args.ablation)}")
    if args.scale == "libero" and (args.ablation or args.choose):
        raise ValueError("the libero study has no --ablation or --choose")
    if args.ablation:
        jobs = [j for name in args.ablation for j in builder.ablation(name, args.values)]
        jobs = list({j.id: j for j in jobs}.values())  # the main study's runs, once
    elif args.choose:
        jobs = builder.choice(args.choose, args.values)
    else:
        jobs = builder.study()
    devices = [f"--trainer.devices={args.devices}", "--trainer.strategy=ddp"] if args.devices > 1 else []
    extra = {experiment: devices for experiment in ("pretrain", "fewshot", "multitask")} if devices else {}
    missing = sorted({j.args[1] for j in jobs if j.kind == "fit" and not (cwd / j.args[1]).is_file()})
    if missing:  # Snakemake would fail later, in a traceback per job
        raise ValueError(
            f"{cwd / missing[0]}: no such config ({len(missing)} missing); prise-study reads configs/ "
            "from the folder it runs in: run it from the repository's root"
        )
    data = cwd / scale.data_dir
    if data.exists() and not data.is_dir():
        raise ValueError(f"--data_dir {data}: is a file; expected a folder for the demo files")
    root = (cwd / scale.root).resolve()
    return Plan(root, cwd, jobs, (cwd / args.results).resolve() if args.results else None, extra)


def check_libero_data(data: Path, tasks: Sequence[str]) -> None:
    """LIBERO's demos are downloaded, not generated: both suites' folders must hold them."""
    for suite, wanted in (("libero_90", ()), ("libero_10", tasks)):
        folder = data / suite
        files = sorted(folder.glob(f"*{DEMO_SUFFIX}")) if folder.is_dir() else []
        if not files:
            raise ValueError(f"{folder}: no LIBERO demo files (*{DEMO_SUFFIX}); {DOWNLOAD_HINT}")
        missing = [t for t in wanted if not (folder / f"{t}{DEMO_SUFFIX}").is_file()]
        if missing:
            raise ValueError(f"{folder}: no demo file for {missing}; {DOWNLOAD_HINT}")


@stops_quietly_on_closed_pipe
def main(argv: Sequence[str] | None = None, cwd: Path | None = None) -> int:
    """``cwd``: where configs are found and commands run (default: the current folder)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    cut = argv.index("--") if "--" in argv else len(argv)
    args, snakemake = build_parser().parse_args(argv[:cut]), argv[cut + 1 :]
    cwd = (cwd or Path.cwd()).resolve()
    try:
        if args.threads is not None and args.threads < 1:
            raise ValueError(f"--threads {args.threads}: expected at least 1")
        plan = plan_of(args, cwd)
        if args.drain:
            if not request_drain(plan.root):
                print(f"{plan.root}: no prise-study runs this study now; nothing to drain")
                return 0
            print(
                f"{plan.root}: draining ({drain_file(plan.root)}): the runs the study has started "
                f"finish, no other starts, then it ends (exit status {DRAINED})"
            )
            return 0
        if args.scale == "libero":
            check_libero_data(cwd / (args.data or LIBERO.data_dir), args.tasks or LIBERO.fewshot_tasks)
        if args.results and not (args.status or args.dry_run):  # they write nothing
            restored = restore_results(plan.archive, plan.root)
            print(f"results: {len(restored)} files restored from {args.results} into {plan.root}")
        if args.dry_run:
            snakemake += ["--dry-run"]
        if args.status:
            snakemake += ["--summary"]
        code = run(plan, args.processes, snakemake, capture=args.dry_run or args.status, threads=args.threads)
    except (StudyBusy, ValueError) as err:
        print(f"prise: error: {err}", file=sys.stderr)
        return 1
    if code == DRAINED:
        print(f"\nstudy drained: {plan.root}: the runs it had started are finished; start it again to go on")
        return code
    if code == 0 and not (args.dry_run or args.status):
        print(
            f"\nstudy done: {plan.root} (tables: report*.md, ablations/, choices/; "
            "wall times: .study/benchmarks/)"
        )
        print(
            "upload the offline wandb runs later with:  wandb sync " + f"{plan.root}/*/*/wandb/offline-run-*"
        )
    return code


if __name__ == "__main__":
    sys.exit(main())
