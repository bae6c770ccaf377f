"""`prise-report RUN_DIRS...`: the paper's table from runs' ``eval/results.json`` files.

Rows are methods, columns tasks and their mean; each cell is the success rate in percent, mean
± std over seeds, under three figures side by side: the *best* evaluated checkpoint, picked and
scored on the validation episodes (the paper's figure) / the checkpoint they *selected* and the
*final* one, both scored on test episodes (runs scored on validation episodes only show best /
final). The mean column holds the seeds that have finished every task (the seeds column says
"k of n" while only k of n have).

Then the statistics (`prise.report.statistics`, rliable): mean and IQM over seeds x tasks with 95%
stratified bootstrap intervals, and the probability that PRISE improves on its alternatives.
Figures go beside the markdown: bars, interval estimates and success per task. Every run of one
report must have run the same protocol (episodes, evaluation seed, evaluated checkpoints).

    prise-report runs/metaworld_cpu/fewshot --out runs/metaworld_cpu/report.md

With ``--cost``, what each method costs (`prise.report.cost_table`); ``--methods`` picks rows,
``--seeds`` the seeds (every method of a table on the same seeds, where some ran more).
With ``--against DIR``, each method's success beside another archive's of the same protocol,
paired by seed and task, and the difference with its interval (`prise.report.paired_comparison`):

    prise-report results/cpu_goal_hidden/fewshot --against results/cpu/fewshot \
        --labels "goal hidden" "full state"

The docs' tables are generated from the archive in results/ (`prise.report.doc_tables`):

    prise-report --docs docs/*.md README.md            # regenerate their marked blocks
    prise-report --docs docs/*.md README.md --check    # exit 1 naming each stale block
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from prise.cli.argument_parser import PriseArgumentParser
from prise.cli.closed_pipe import stops_quietly_on_closed_pipe
from prise.report.paired_comparison import DEFAULT_LABELS
from prise.report.statistics import BOOTSTRAP_REPS
from prise.report.tables import PAPER, report


@stops_quietly_on_closed_pipe
def main(argv: Sequence[str] | None = None) -> int:
    parser = PriseArgumentParser(
        prog="prise-report", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("runs", nargs="*", help="run folders, folders of runs, or results.json files")
    parser.add_argument(
        "--docs",
        nargs="+",
        type=Path,
        metavar="MARKDOWN",
        help="regenerate the generated-table blocks of these markdown files from the archive "
        "(paths in the blocks are relative to the current directory, the repository root)",
    )
    parser.add_argument(
        "--check", action="store_true", help="with --docs: change nothing, exit 1 if a block is stale"
    )
    parser.add_argument(
        "--out",
        type=Path,
        help="write the table here (markdown) and its figures beside it (.png); a report written "
        "before is remade, any other existing file is refused",
    )
    parser.add_argument("--paper", choices=sorted(PAPER), help="add the paper's figure for each method")
    parser.add_argument(
        "--reps",
        type=int,
        default=BOOTSTRAP_REPS,
        help=f"bootstrap replications of the confidence intervals (default: {BOOTSTRAP_REPS}, rliable's)",
    )
    parser.add_argument(
        "--methods",
        nargs="+",
        metavar="METHOD",
        help="only these methods' runs (default: every method found)",
    )
    parser.add_argument(
        "--seeds",
        nargs="+",
        type=int,
        metavar="SEED",
        help="only these seeds' runs (default: every seed found): every method on the same seeds "
        "where some ran more",
    )
    parser.add_argument(
        "--cost",
        action="store_true",
        help="add what each method costs: the representation's fit (s), training and rollout steps/s, "
        "rollout against the bare environments (from each run's timing.json and results/bench)",
    )
    parser.add_argument(
        "--pretrain",
        nargs="+",
        type=Path,
        default=[],
        metavar="DIR",
        help="with --cost: folders of the pretraining runs, for stage I and stage II seconds",
    )
    parser.add_argument(
        "--against",
        nargs="+",
        type=Path,
        default=[],
        metavar="DIR",
        help="another archive of the same methods: add each method's success in both, paired by seed "
        "and task, and the difference with its interval (e.g. the goal hidden against the full state)",
    )
    parser.add_argument(
        "--labels",
        nargs=2,
        metavar=("THIS", "THAT"),
        help="with --against: what the runs and the other archive are, for the table's columns",
    )
    args = parser.parse_args(argv)
    if args.docs:
        return _docs(args.docs, args.check)
    if args.check:
        parser.error("--check goes with --docs")
    if not args.runs:
        parser.error("give run folders (or --docs MARKDOWN...)")
    if args.labels and not args.against:
        parser.error("--labels goes with --against")
    if args.reps < 100:
        parser.error(f"--reps {args.reps}: need at least 100 bootstrap replications")
    try:
        print(
            report(
                args.runs,
                args.out,
                args.paper,
                args.reps,
                args.methods,
                args.cost,
                args.pretrain,
                against=args.against,
                against_labels=tuple(args.labels or DEFAULT_LABELS),
                seeds=args.seeds,
            )
        )
    except (FileNotFoundError, ValueError) as err:
        print(f"prise: error: {err}", file=sys.stderr)
        return 1
    if args.out is not None:
        print(f"\nwritten: {args.out} and its figures beside it ({args.out.stem}*.png)")
    return 0


def _docs(docs: Sequence[Path], check: bool) -> int:
    from prise.report.doc_tables import DocTableError, update_docs

    try:
        stale = update_docs(docs, Path.cwd(), check)
    except DocTableError as err:
        print(f"prise: error: {err}", file=sys.stderr)
        return 1
    for block in stale:
        print(block if check else f"regenerated: {block.doc}:{block.line} <!-- {block.header} -->")
    if check and stale:
        print("prise: error: run `prise-report --docs ...` (without --check) and commit", file=sys.stderr)
        return 1
    if not stale:
        print(f"up to date: {', '.join(map(str, docs))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
