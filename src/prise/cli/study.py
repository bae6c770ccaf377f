"""`prise-study`'s command line: the MetaWorld study (`prise.study.study.Study`) at a scale, one of its
ablations or choices, its status, or both LIBERO protocols (`prise.study.libero`)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path

from prise.cli.closed_pipe import stops_quietly_on_closed_pipe
from prise.experiments.ablations import ABLATIONS
from prise.experiments.choices import CHOICES
from prise.experiments.scales import SCALES
from prise.study.ablation_runs import ablate
from prise.study.archive import restore_results
from prise.study.status import status_table
from prise.study.study import Study
from prise.study.study import __doc__ as STUDY_DOC


@stops_quietly_on_closed_pipe
def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="prise-study", description=STUDY_DOC, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("scale", choices=[*sorted(SCALES), "libero"],
                        help="MetaWorld: quickstart, cpu (state) or paper (pixels); libero: both LIBERO protocols")  # fmt: skip
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=[0],
        help="seeds: each pretrains once and trains every few-shot run (default: 0; the paper: 0 1 2 3)",
    )
    parser.add_argument("--tasks", nargs="+", help="held-out tasks (default: the scale's)")
    parser.add_argument("--methods", nargs="+", help="methods (default: all of the scale's)")
    parser.add_argument("--devices", type=int, default=1, help="devices per run (DDP when > 1)")
    parser.add_argument("--ablation", choices=sorted(ABLATIONS), nargs="+",
                        help="run the paper's ablations, one after the other (PRISE only; act_chunk: ACT), instead of the method table: "
                        + "; ".join(f"{a.name}: {a.about} (values {', '.join(a.values)})" for a in ABLATIONS.values()))  # fmt: skip
    parser.add_argument("--choose", choices=sorted(CHOICES),
                        help="pick a tuned setting on pretraining tasks' validation data (never the held-out tasks): "
                        + "; ".join(f"{c.ablation.name}: {c.metric} on {', '.join(c.tasks)}" for c in CHOICES.values()))  # fmt: skip
    parser.add_argument(
        "--values", nargs="+", help="the ablation's (or choice's) values (default: the paper's)"
    )
    parser.add_argument(
        "--data", help="libero: the folder holding LIBERO's libero_90/ and libero_10/ (default: data/libero)"
    )
    parser.add_argument("--root", help="libero: where the runs go (default: runs/libero)")
    parser.add_argument("--results", metavar="DIR",
                        help="an archive of the study's results without checkpoints, to commit (prise.study.archive): "
                        "restored into the study's root first (finished runs are skipped), each finished run copied into it")  # fmt: skip
    parser.add_argument("--status", action="store_true",
                        help="print where the study (these seeds, methods, tasks; with --ablation, its runs) stands and its wall time by phase, start nothing")  # fmt: skip
    parser.add_argument("--dry-run", action="store_true", help="libero: check the data and print every command, run nothing")  # fmt: skip
    args = parser.parse_args(argv)
    try:
        if args.scale == "libero":
            return _libero(args)
        if args.data or args.root or args.dry_run:
            raise ValueError("--data, --root and --dry-run are options of the libero study")
        if args.ablation and args.values and len(args.ablation) > 1:
            raise ValueError(f"--values belongs to one ablation; --ablation names {len(args.ablation)}")
        study = Study(SCALES[args.scale], args.seeds, args.tasks, args.methods, args.devices)
        if args.results and not args.status:  # --status writes nothing
            restored = restore_results(args.results, study.root)
            print(f"results: {len(restored)} files restored from {args.results} into {study.root}")
            study.results = Path(args.results)
        if args.status:
            if args.choose:
                raise ValueError(
                    "--status shows the method table's or an ablation's runs; it takes no --choose"
                )
            if args.ablation:
                from prise.study.ablation_runs import ablation_progress

                for name in args.ablation:
                    progress = ablation_progress(study, name, args.values)
                    plan = list(progress.runs.values())
                    print(status_table(study.root, plan, progress.path.parent, progress.expected_s))
            else:
                print(status_table(study.root, study.plan(), expected_s=study.scale.expected_s))
            return 0
        if args.ablation and args.choose:
            raise ValueError("--ablation and --choose are separate studies: give one")
        if args.ablation:
            for name in args.ablation:  # each leaves its last runs to others: no idle core between
                ablate(study, name, args.values)
        elif args.choose:
            study.choose(args.choose, args.values)
        else:
            if args.values:
                raise ValueError("--values needs --ablation or --choose")
            study.run()
        study.save()  # the tables too
    except (RuntimeError, ValueError) as err:
        print(f"prise-study: error: {err}", file=sys.stderr)
        return 1
    return 0


def _libero(args: argparse.Namespace) -> int:
    from prise.experiments.libero import LIBERO
    from prise.study.libero import LiberoStudy

    if args.ablation or args.choose or args.values:
        raise ValueError("the libero study has no --ablation, --choose or --values")
    scale = dataclasses.replace(LIBERO, data_dir=args.data or LIBERO.data_dir, root=args.root or LIBERO.root)
    print(LiberoStudy(scale, args.seeds, args.tasks, args.methods, args.devices, args.dry_run).run())
    return 0


if __name__ == "__main__":
    sys.exit(main())
