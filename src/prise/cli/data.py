"""`prise-data`: generate MetaWorld demonstrations, inspect and hash demo files, convert LeRobot sets.

prise-data metaworld --tasks mt45 --demos 100 --obs pixels --out data/metaworld
prise-data inspect data/metaworld
prise-data hashes data/metaworld_state --against results/cpu2/demo_hashes.json
prise-data lerobot import path/to/lerobot_set --out data/imported
prise-data lerobot export data/metaworld_state --out exports/metaworld_state
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from prise.cli.argument_parser import PriseArgumentParser
from prise.cli.closed_pipe import stops_quietly_on_closed_pipe
from prise.cli.lerobot_commands import add_lerobot_parser, run_lerobot
from prise.core.suites import DEMO_SUFFIX, expand_metaworld_tasks
from prise.data.demo_file import DemoFileError, DemoFileSummary, inspect_demo_file


def unwrapped_console(stderr: bool = False) -> Console:
    """A console that wraps lines only for a person: printed to a pipe or file, lines stay whole
    (rich would otherwise wrap and truncate at 80 columns, and a grep would miss them)."""
    stream = sys.stderr if stderr else sys.stdout
    return Console(stderr=stderr, soft_wrap=True, width=None if stream.isatty() else 10_000)


console = unwrapped_console(stderr=True)


def _split_tasks(values: Sequence[str]) -> list[str]:
    return [t for v in values for t in v.split(",") if t.strip()]


def build_parser() -> argparse.ArgumentParser:
    parser = PriseArgumentParser(
        prog="prise-data", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="command", required=True)

    mw = sub.add_parser(
        "metaworld",
        help="generate scripted MetaWorld v3 demonstrations (one LIBERO-layout HDF5 file per task)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    mw.add_argument(
        "--tasks",
        nargs="+",
        default=["mt45"],
        help="task names (reach-v3 or reach) or sets: mt50, mt45 (MT50 without the held-out five), "
        "heldout5 (hand-insert, box-close, disassemble, stick-pull, pick-place-wall); "
        "comma or space separated",
    )
    mw.add_argument("--demos", type=int, default=100, help="successful demonstrations per task")
    mw.add_argument(
        "--obs",
        choices=["state", "pixels"],
        default="state",
        help="pixels adds upright RGB frames to the state",
    )
    mw.add_argument("--camera", default="corner", help="MuJoCo camera for pixel observations")
    mw.add_argument("--size", type=int, default=84, help="frame height and width in pixels")
    mw.add_argument(
        "--seed", type=int, default=0, help="base seed; each task's seed derives from it and the task name"
    )
    mw.add_argument(
        "--noise", type=float, default=0.0, help="std of Gaussian noise added to the scripted actions"
    )
    mw.add_argument(
        "--max_steps", type=int, default=500, help="episode step limit; episodes without success are dropped"
    )
    mw.add_argument("--workers", type=int, default=1, help="worker processes (one task at a time each)")
    mw.add_argument(
        "--default_look",
        action="store_true",
        help="keep MetaWorld's shadows and reflections (about 4x slower to render in software GL)",
    )
    mw.add_argument(
        "--compression",
        choices=["none", "lzf", "gzip"],
        default="none",
        help="HDF5 compression of images: none loads training windows fastest; lzf makes files ~2.2x smaller "
        "and windows load about half as fast (low-dim data is always gzip)",
    )
    mw.add_argument("--out", type=Path, default=Path("data/metaworld"), help="output folder")
    mw.add_argument(
        "--overwrite",
        action="store_true",
        help="replace files made with other settings (by default the run stops and names them)",
    )

    insp = sub.add_parser(
        "inspect", help="validate demo files and print what they hold; exits 1 on a malformed file"
    )
    insp.add_argument(
        "paths",
        nargs="+",
        type=Path,
        help=f"files or folders (folders are searched for *{DEMO_SUFFIX} and *.hdf5)",
    )
    insp.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object per file (invalid files: valid=false, error)",
    )
    hashes = sub.add_parser(
        "hashes",
        help="print each demo file's hashes as JSON (bytes and contents), or compare them with a "
        "record; exits 1 when a file differs",
    )
    hashes.add_argument("paths", nargs="+", type=Path, help="files or folders of demo files")
    hashes.add_argument(
        "--against",
        type=Path,
        help="a JSON of this command's output, or a results.json (its provenance's demo hashes): "
        "compare with it instead of printing",
    )
    add_lerobot_parser(sub)
    return parser


def run_metaworld(args: argparse.Namespace) -> int:
    from prise.sources.metaworld import GenerationConfig, generate

    try:
        tasks = expand_metaworld_tasks(_split_tasks(args.tasks))
        cfg = GenerationConfig(
            demos=args.demos,
            obs=args.obs,
            camera=args.camera,
            size=args.size,
            seed=args.seed,
            noise=args.noise,
            max_steps=args.max_steps,
            fast_render=not args.default_look,
            compression=args.compression,
        )
    except ValueError as err:
        console.print(f"[red]prise: error:[/red] {escape(str(err))}", soft_wrap=True)
        return 2
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        console.print(
            f"[red]prise: error:[/red] --out {escape(str(out))}: is a file; expected a folder for demo files"
        )
        return 2
    start = time.perf_counter()
    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=console, transient=False) as progress:
        overall = progress.add_task(f"{len(tasks)} tasks", total=len(tasks) * cfg.demos)
        done: dict[str, int] = {}

        def on_progress(task: str, episodes: int) -> None:
            done[task] = episodes
            progress.update(
                overall, completed=min(sum(done.values()), len(tasks) * cfg.demos), description=task
            )

        failure: str | None = None
        try:
            results = generate(
                tasks, args.out, cfg, workers=args.workers, progress=on_progress, overwrite=args.overwrite
            )
        except RuntimeError as err:
            failure = str(err)
        except OSError as err:  # a read-only or full --out: nothing half-written stays (temp files)
            failure = f"--out {err.filename or out}: cannot write ({err.strerror})"
        if failure is None:
            progress.update(overall, completed=len(tasks) * cfg.demos, description=f"{len(tasks)} tasks")
    if failure is not None:  # after the progress bar's last line: the error is what the user reads last
        console.print(f"[red]prise: error:[/red] {escape(failure)}", soft_wrap=True)
        return 1
    elapsed = time.perf_counter() - start
    table = Table(title=f"MetaWorld demos in {args.out} ({args.obs}, {elapsed:.0f} s)")
    for col in ("task", "demos", "failed", "steps", "status"):
        table.add_column(col)
    for r in results:
        table.add_row(
            r.task,
            str(r.successes),
            str(r.failures),
            str(r.steps),
            "skipped (complete)" if r.skipped else "written",
        )
    unwrapped_console().print(table)
    failed = sum(r.failures for r in results)
    tried = sum(r.successes + r.failures for r in results if not r.skipped)
    if tried:
        console.print(f"{failed} of {tried} episodes failed and were dropped.")
    return 0


def find_demo_files(paths: Sequence[Path]) -> list[Path]:
    """Expand folders into the HDF5 files they hold; files are kept as given."""
    files: list[Path] = []
    for p in paths:
        if p.is_dir():
            files.extend(sorted(p.rglob("*.hdf5")))
        else:
            files.append(p)
    return files


def print_summary(out: Console, s: DemoFileSummary) -> None:
    lengths = s.demo_lengths
    out.print(f"[bold]{s.path}[/bold]")
    out.print(f'  task: {s.task}   instruction: "{s.language}"')
    out.print(
        f"  {s.num_demos} demos, {s.total_steps} steps (length {min(lengths)}-{max(lengths)}, "
        f"mean {s.total_steps / s.num_demos:.1f})"
    )
    images = f"images stored {s.image_convention}" if any(o.is_image for o in s.obs.values()) else "no images"
    out.print(f"  actions: {s.action_dim}-d in [{s.action_min:.3f}, {s.action_max:.3f}]   {images}")
    table = Table(box=None, padding=(0, 2))
    table.add_column("obs key")
    table.add_column("shape (per step)")
    table.add_column("dtype")
    for key, spec in s.obs.items():
        table.add_row(key, str(spec.shape), spec.dtype)
    out.print(table)


def run_inspect(args: argparse.Namespace) -> int:
    files = find_demo_files(args.paths)
    if not files:
        console.print(f"[red]prise: error:[/red] no .hdf5 files under {', '.join(map(str, args.paths))}")
        return 1
    out = unwrapped_console()
    bad: list[DemoFileError] = []
    for path in files:
        try:
            summary = inspect_demo_file(path)
        except DemoFileError as err:
            bad.append(err)
            if args.json:
                print(json.dumps({"path": str(path), "valid": False, "error": str(err)}), flush=True)
            elif len(files) > 1:  # one file's error is the last line alone
                console.print(f"[red]invalid:[/red] {escape(str(err))}")
            continue
        if args.json:
            print(json.dumps({"valid": True, **asdict(summary)}), flush=True)
        else:
            print_summary(out, summary)
    if not args.json:
        out.print(f"{len(files) - len(bad)} valid, {len(bad)} invalid file(s)")
    if bad:  # the last line, as in every tool: the file and what is wrong, or how many are
        what = (
            str(bad[0])
            if len(bad) == 1
            else f"{len(bad)} of {len(files)} demo files are invalid (listed above)"
        )
        console.print(f"prise: error: {escape(what)}", markup=True, highlight=False)
    return 1 if bad else 0


def run_hashes(args: argparse.Namespace) -> int:
    from prise.data.demo_hashes import compare_hashes, demo_hashes, read_hash_record

    files = find_demo_files(args.paths)
    if not files:
        console.print(f"[red]prise: error:[/red] no .hdf5 files under {', '.join(map(str, args.paths))}")
        return 1
    try:
        record = read_hash_record(args.against) if args.against else None
        got = demo_hashes(files)
    except (DemoFileError, ValueError) as err:
        console.print(f"prise: error: {escape(str(err))}", markup=True, highlight=False)
        return 1
    if record is None:
        print(json.dumps(got, indent=1))
        return 0
    lines, differing = compare_hashes(got, record)
    out = unwrapped_console()
    for line in lines:
        out.print(line, markup=False, highlight=False)
    if differing:
        console.print(f"prise: error: {differing} of {len(lines)} file(s) differ from {args.against}")
        return 1
    return 0


@stops_quietly_on_closed_pipe
def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "metaworld":
        return run_metaworld(args)
    if args.command == "hashes":
        return run_hashes(args)
    if args.command == "lerobot":
        return run_lerobot(args, console)
    return run_inspect(args)


if __name__ == "__main__":
    sys.exit(main())
