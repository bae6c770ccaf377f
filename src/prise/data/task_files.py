"""Finding the ``{task}_demo.hdf5`` files of task names and suites under a data folder."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from prise.core.suites import DEMO_SUFFIX, LIBERO_SUITE_SIZES, LIBERO_SUITES, METAWORLD_SUITES, task_name_of
from prise.core.user_warning import warn_user

ALL_TASKS = "all"  # every demo file of the folder


class TaskListError(ValueError):
    """A ``tasks`` list that names a task twice, or a task whose file is found twice."""


def _libero_suite_files(suite: str, data_dir: Path) -> list[Path]:
    """Files of a LIBERO suite: LIBERO's download puts each suite in a folder of its own name."""
    folder = data_dir / suite
    if folder.is_dir():
        files = sorted(folder.glob(f"*{DEMO_SUFFIX}"))
        size = LIBERO_SUITE_SIZES.get(suite)
        if size is not None and len(files) < size:
            warn_user(
                f"{folder}: {len(files)} of {suite}'s {size} task files; the run trains on these "
                f"{len(files)} only (download the rest with LIBERO's download_libero_datasets.py)"
            )
        return files
    try:  # files copied flat into data_dir: pick them by the benchmark's task names
        from libero.libero import benchmark
    except ImportError as err:
        raise FileNotFoundError(
            f"LIBERO suite {suite!r}: no folder {folder}, and the `libero` extra is not installed "
            "to list the suite's tasks"
        ) from err
    names = benchmark.get_benchmark_dict()[suite]().get_task_names()
    return [data_dir / f"{n}{DEMO_SUFFIX}" for n in names]


def resolve_task_files(tasks: Sequence[str], data_dir: str | Path) -> list[Path]:
    """Map task names and suite names to their ``{task}_demo.hdf5`` files under ``data_dir``.

    Args:
        tasks: task names (file stems without ``_demo.hdf5``), MetaWorld sets (``mt50``, ``mt45``,
            ``heldout5``), LIBERO suites (``libero_90``, ``libero_10``) or ``all``: every demo file
            directly in ``data_dir`` (an imported LeRobot set's tasks, whatever their names).
        data_dir: folder that holds the files (LIBERO suites may sit in sub-folders named after them).
    """
    root = Path(data_dir)
    files: list[Path] = []
    named_by: dict[Path, str] = {}
    for name in tasks:
        if name == ALL_TASKS:
            found = sorted(root.glob(f"*{DEMO_SUFFIX}"))
            if not found:
                raise FileNotFoundError(f"tasks: [{ALL_TASKS}]: no *{DEMO_SUFFIX} file in {root}")
        elif name in LIBERO_SUITES:
            found = _libero_suite_files(name, root)
        elif name.lower() in METAWORLD_SUITES:
            found = [root / f"{t}{DEMO_SUFFIX}" for t in METAWORLD_SUITES[name.lower()]]
        else:
            direct = root / f"{name}{DEMO_SUFFIX}"
            candidates = [p for p in (direct, *sorted(root.glob(f"*/{name}{DEMO_SUFFIX}"))) if p.exists()]
            if len(candidates) > 1:
                raise TaskListError(
                    f"task {name!r}: {len(candidates)} demo files under {root}: "
                    f"{[str(p) for p in candidates]}; keep one, or point data_dir at one folder"
                )
            found = candidates or [direct]
        for f in found:
            if f in named_by:
                again = "twice" if named_by[f] == name else f"as {name!r} and in {named_by[f]!r}"
                raise TaskListError(f"tasks: {task_name_of(f)} is named {again}; name each task once")
            named_by[f] = name
            files.append(f)
    missing = [str(f) for f in files if not f.exists()]
    if missing:
        raise FileNotFoundError(
            f"{len(missing)} demo file(s) not found under {root}: {missing[:5]}"
            + (" ..." if len(missing) > 5 else "")
            + ". Generate MetaWorld demos with `prise-data metaworld`, or download LIBERO's."
        )
    if not files:
        raise ValueError("`tasks` is empty: name at least one task or suite")
    return files
