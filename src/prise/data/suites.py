"""Named task sets: MetaWorld MT50 and its PRISE split, and the LIBERO suites.

The paper pretrains on MT45 (MT50 without five held-out tasks) and evaluates 5-shot adaptation on
the held-out five (Zheng et al., 2024, Sec. 6.1).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

MT50: tuple[str, ...] = (
    "assembly-v3", "basketball-v3", "bin-picking-v3", "box-close-v3", "button-press-topdown-v3",
    "button-press-topdown-wall-v3", "button-press-v3", "button-press-wall-v3", "coffee-button-v3",
    "coffee-pull-v3", "coffee-push-v3", "dial-turn-v3", "disassemble-v3", "door-close-v3",
    "door-lock-v3", "door-open-v3", "door-unlock-v3", "hand-insert-v3", "drawer-close-v3",
    "drawer-open-v3", "faucet-open-v3", "faucet-close-v3", "hammer-v3", "handle-press-side-v3",
    "handle-press-v3", "handle-pull-side-v3", "handle-pull-v3", "lever-pull-v3", "pick-place-wall-v3",
    "pick-out-of-hole-v3", "pick-place-v3", "plate-slide-v3", "plate-slide-side-v3",
    "plate-slide-back-v3", "plate-slide-back-side-v3", "peg-insert-side-v3", "peg-unplug-side-v3",
    "soccer-v3", "stick-push-v3", "stick-pull-v3", "push-v3", "push-wall-v3", "push-back-v3",
    "reach-v3", "reach-wall-v3", "shelf-place-v3", "sweep-into-v3", "sweep-v3", "window-open-v3",
    "window-close-v3",
)  # fmt: skip
HELDOUT5: tuple[str, ...] = (
    "hand-insert-v3", "box-close-v3", "disassemble-v3", "stick-pull-v3", "pick-place-wall-v3",
)  # fmt: skip
MT45: tuple[str, ...] = tuple(t for t in MT50 if t not in HELDOUT5)

METAWORLD_SUITES: dict[str, tuple[str, ...]] = {"mt50": MT50, "mt45": MT45, "heldout5": HELDOUT5}
LIBERO_SUITES: tuple[str, ...] = ("libero_90", "libero_10")
DEMO_SUFFIX = "_demo.hdf5"


def expand_metaworld_tasks(names: Iterable[str]) -> list[str]:
    """Expand set names (``mt50``, ``mt45``, ``heldout5``) and check task names; keeps order, drops repeats.

    A task may be given without its ``-v3`` suffix.
    """
    out: list[str] = []
    for raw in names:
        name = raw.strip()
        if not name:
            continue
        if name.lower() in METAWORLD_SUITES:
            tasks: Sequence[str] = METAWORLD_SUITES[name.lower()]
        else:
            task = name if name.endswith("-v3") else f"{name}-v3"
            if task not in MT50:
                raise ValueError(
                    f"unknown MetaWorld task {raw!r}: expected an MT50 task name (e.g. 'reach-v3') "
                    f"or one of the sets {sorted(METAWORLD_SUITES)}"
                )
            tasks = [task]
        out.extend(t for t in tasks if t not in out)
    return out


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


def task_name_of(path: str | Path) -> str:
    """The task name a demo file stands for: its file name without ``_demo.hdf5``."""
    name = Path(path).name
    return name[: -len(DEMO_SUFFIX)] if name.endswith(DEMO_SUFFIX) else Path(path).stem
