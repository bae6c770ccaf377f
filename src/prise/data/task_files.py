"""Finding the ``{task}_demo.hdf5`` files of task names and suites under a data folder."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from prise.core.suites import DEMO_SUFFIX, LIBERO_SUITES, METAWORLD_SUITES


def _libero_suite_files(suite: str, data_dir: Path) -> list[Path]:
    """Files of a LIBERO suite: LIBERO's download puts each suite in a folder of its own name."""
    folder = data_dir / suite
    if folder.is_dir():
        return sorted(folder.glob(f"*{DEMO_SUFFIX}"))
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
            ``heldout5``) or LIBERO suites (``libero_90``, ``libero_10``).
        data_dir: folder that holds the files (LIBERO suites may sit in sub-folders named after them).
    """
    root = Path(data_dir)
    files: list[Path] = []
    for name in tasks:
        if name in LIBERO_SUITES:
            found = _libero_suite_files(name, root)
        elif name.lower() in METAWORLD_SUITES:
            found = [root / f"{t}{DEMO_SUFFIX}" for t in METAWORLD_SUITES[name.lower()]]
        else:
            direct = root / f"{name}{DEMO_SUFFIX}"
            nested = sorted(root.glob(f"*/{name}{DEMO_SUFFIX}"))
            found = [direct if direct.exists() or not nested else nested[0]]
        files.extend(f for f in found if f not in files)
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
