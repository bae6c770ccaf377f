"""Named task sets: MetaWorld MT50 and its PRISE split, and the LIBERO suites.

The paper pretrains on MT45 (MT50 without five held-out tasks) and evaluates 5-shot adaptation on
the held-out five (Zheng et al., 2024, Sec. 6.1).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

MT50: tuple[str, ...] = (
    "assembly-v3",
    "basketball-v3",
    "bin-picking-v3",
    "box-close-v3",
    "button-press-topdown-v3",
    "button-press-topdown-wall-v3",
    "button-press-v3",
    "button-press-wall-v3",
    "coffee-button-v3",
    "coffee-pull-v3",
    "coffee-push-v3",
    "dial-turn-v3",
    "disassemble-v3",
    "door-close-v3",
    "door-lock-v3",
    "door-open-v3",
    "door-unlock-v3",
    "hand-insert-v3",
    "drawer-close-v3",
    "drawer-open-v3",
    "faucet-open-v3",
    "faucet-close-v3",
    "hammer-v3",
    "handle-press-side-v3",
    "handle-press-v3",
    "handle-pull-side-v3",
    "handle-pull-v3",
    "lever-pull-v3",
    "pick-place-wall-v3",
    "pick-out-of-hole-v3",
    "pick-place-v3",
    "plate-slide-v3",
    "plate-slide-side-v3",
    "plate-slide-back-v3",
    "plate-slide-back-side-v3",
    "peg-insert-side-v3",
    "peg-unplug-side-v3",
    "soccer-v3",
    "stick-push-v3",
    "stick-pull-v3",
    "push-v3",
    "push-wall-v3",
    "push-back-v3",
    "reach-v3",
    "reach-wall-v3",
    "shelf-place-v3",
    "sweep-into-v3",
    "sweep-v3",
    "window-open-v3",
    "window-close-v3",
)
HELDOUT5: tuple[str, ...] = (
    "hand-insert-v3",
    "box-close-v3",
    "disassemble-v3",
    "stick-pull-v3",
    "pick-place-wall-v3",
)
MT45: tuple[str, ...] = tuple(t for t in MT50 if t not in HELDOUT5)

METAWORLD_SUITES: dict[str, tuple[str, ...]] = {"mt50": MT50, "mt45": MT45, "heldout5": HELDOUT5}
LIBERO_SUITES: tuple[str, ...] = ("libero_90", "libero_10")
LIBERO_SUITE_SIZES: dict[str, int] = {"libero_90": 90, "libero_10": 10}  # task files per suite
# The LIBERO-LONG tasks of the paper's 5-shot table (Zheng et al., 2024, Table 3): the first 8 of libero_10.
LIBERO10_FEWSHOT8: tuple[str, ...] = (
    "LIVING_ROOM_SCENE2_put_both_the_alphabet_soup_and_the_tomato_sauce_in_the_basket",
    "LIVING_ROOM_SCENE2_put_both_the_cream_cheese_box_and_the_butter_in_the_basket",
    "KITCHEN_SCENE3_turn_on_the_stove_and_put_the_moka_pot_on_it",
    "KITCHEN_SCENE4_put_the_black_bowl_in_the_bottom_drawer_of_the_cabinet_and_close_it",
    "LIVING_ROOM_SCENE5_put_the_white_mug_on_the_left_plate_and_put_the_yellow_and_white_mug_on_the_right_plate",  # noqa: E501 (a task name)
    "STUDY_SCENE1_pick_up_the_book_and_place_it_in_the_back_compartment_of_the_caddy",
    "LIVING_ROOM_SCENE6_put_the_white_mug_on_the_plate_and_put_the_chocolate_pudding_to_the_right_of_the_plate",  # noqa: E501 (a task name)
    "LIVING_ROOM_SCENE1_put_both_the_alphabet_soup_and_the_cream_cheese_box_in_the_basket",
)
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


def task_name_of(path: str | Path) -> str:
    """The task name a demo file stands for: its file name without ``_demo.hdf5``."""
    name = Path(path).name
    return name[: -len(DEMO_SUFFIX)] if name.endswith(DEMO_SUFFIX) else Path(path).stem
