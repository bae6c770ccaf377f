"""`prise-data lerobot import|export`: LeRobotDataset folders to and from our demo files.

prise-data lerobot import path/to/lerobot_set --out data/imported
prise-data lerobot export data/metaworld_state --out exports/metaworld_state
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from prise.data.demo_file import DemoFileError


def add_lerobot_parser(sub: Any) -> None:
    """``lerobot import`` and ``lerobot export`` under ``prise-data``'s subcommands."""
    lerobot = sub.add_parser(
        "lerobot", help="convert LeRobotDataset folders (v3.0; v2.1 read) to and from ours"
    )
    verbs = lerobot.add_subparsers(dest="verb", required=True)
    imp = verbs.add_parser(
        "import",
        help="a LeRobot dataset folder -> one demo file per task (streamed; existing files refused)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    imp.add_argument("src", type=Path, help="the dataset's root (holding meta/info.json)")
    imp.add_argument("--out", type=Path, required=True, help="folder for the {task}_demo.hdf5 files")
    exp = verbs.add_parser(
        "export",
        help="every demo file of a folder -> one LeRobot v3.0 dataset (a new folder)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    exp.add_argument("data_dir", type=Path, help="a folder of *_demo.hdf5 files (searched recursively)")
    exp.add_argument(
        "--out",
        type=Path,
        required=True,
        help="the dataset folder to make (it must not exist)",
        default=argparse.SUPPRESS,
    )
    exp.add_argument(
        "--fps",
        type=float,
        default=argparse.SUPPRESS,
        help="frame rate; unset: the benchmark's (MetaWorld 80, LIBERO 20)",
    )
    exp.add_argument("--episodes_per_file", type=int, default=50, help="episodes per data and video file")
    exp.add_argument("--codec", default="libx264", help="video encoder (libx264, libsvtav1, mpeg4)")
    exp.add_argument("--crf", type=int, default=18, help="video quality (0: lossless within --pix_fmt)")
    exp.add_argument(
        "--pix_fmt",
        default="yuv420p",
        choices=["yuv420p", "yuv444p"],
        help="yuv420p plays everywhere (LeRobot's); yuv444p with --crf 0 keeps frames within 2 levels",
    )


def run_lerobot(args: argparse.Namespace, console: Any) -> int:
    """Run ``prise-data lerobot ...``; errors end in one ``prise: error:`` line."""
    from prise.sources.lerobot.conversion import export_folder, import_dataset
    from prise.sources.lerobot.layout import LeRobotFormatError

    if args.verb == "export" and args.episodes_per_file < 1:
        console.print("[red]prise: error:[/red] --episodes_per_file: expected an integer >= 1")
        return 2
    start = time.perf_counter()
    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    failure = None
    with Progress(*columns, console=console, transient=False) as progress:
        bar = progress.add_task(f"{args.verb}ing episodes", total=None)

        def on_progress(done: int, total: int) -> None:
            progress.update(bar, completed=done, total=total)

        try:
            if args.verb == "import":
                summary = import_dataset(args.src, args.out, progress=on_progress)
            else:
                fps = getattr(args, "fps", None)
                summary = export_folder(
                    args.data_dir, args.out, fps, args.episodes_per_file, args.codec, args.crf, args.pix_fmt,
                    progress=on_progress,
                )  # fmt: skip
        except (LeRobotFormatError, DemoFileError, FileExistsError, FileNotFoundError, ValueError) as err:
            failure = str(err)
        except OSError as err:
            failure = f"{err.filename or args.out}: cannot write ({err.strerror})"
    if failure is not None:  # after the bar: the error is the last line
        console.print(f"[red]prise: error:[/red] {escape(failure)}", soft_wrap=True)
        return 1
    seconds = time.perf_counter() - start
    what = f"{len(summary.written)} demo file(s)" if args.verb == "import" else str(summary.written[0])
    console.print(
        f"{args.verb}ed {summary.episodes} episodes ({summary.frames} frames) -> {what}, {seconds:.1f} s"
    )
    return 0
