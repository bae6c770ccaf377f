"""The scales of the MetaWorld study (quickstart, cpu, paper): tasks, demos, configs and the
methods of the paper's 5-shot table, and each scale's measured time per run."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from prise.core.suites import HELDOUT5

QUICKSTART_PRETRAIN_TASKS = (
    "reach-v3",
    "push-v3",
    "pick-place-v3",
    "push-wall-v3",
    "stick-push-v3",
    "pick-out-of-hole-v3",
    "shelf-place-v3",
    "sweep-v3",
    "coffee-push-v3",
    "door-open-v3",
)


@dataclass(frozen=True)
class Method:
    """A few-shot method: its config, whether it starts from the stage-I checkpoint, and the
    overrides that make it a variant of that config (e.g. PRISE without BPE)."""

    name: str  # the module's method_name (run folders are named after it)
    config: str
    pretrained: bool
    overrides: tuple[str, ...] = ()


@dataclass
class Scale:
    """Everything that differs between the quickstart, the CPU study and the paper's."""

    root: str
    data_dir: str
    obs: str
    pretrain_tasks: Sequence[str]
    pretrain_demos: int
    fewshot_tasks: Sequence[str]
    pretrain_config: str
    methods: Sequence[Method]
    fewshot_demos: int = 5
    generate_args: list[str] = field(default_factory=list)
    paper: str | None = None  # the report's paper column (a benchmark of `prise.report.tables.PAPER`)
    benchmark: str = "metaworld"  # the suite part of run names (`prise.training.tracking.run_naming`)


NO_BPE = "--model.init_args.vocabulary=codes"  # PRISE without BPE: the C codes as the vocabulary


def fewshot_methods(bc: str, act: str, prise: str) -> list[Method]:
    """The paper's 5-shot table (MetaWorld and LIBERO-LONG) from its three configs: BC, ACT
    (scratch and pretrained), PRISE without and with BPE."""
    return [
        Method("bc_scratch", bc, False),
        Method("bc_pretrained", bc, True),
        Method("act", act, False),
        Method("act_pretrained", act, True),
        Method("prise_nobpe", prise, True, (NO_BPE,)),
        Method("prise", prise, True),
    ]


def _methods(folder: str, suffix: str) -> list[Method]:
    return fewshot_methods(
        f"{folder}/bc{suffix}.yaml", f"{folder}/act{suffix}.yaml", f"{folder}/fewshot{suffix}.yaml"
    )


SCALES: dict[str, Scale] = {
    "quickstart": Scale(
        root="runs/quickstart",
        data_dir="data/quickstart",
        obs="state",
        pretrain_tasks=QUICKSTART_PRETRAIN_TASKS,
        pretrain_demos=20,
        fewshot_tasks=("stick-pull-v3", "pick-place-wall-v3"),
        pretrain_config="configs/quickstart/pretrain.yaml",
        methods=[
            Method("bc_scratch", "configs/quickstart/bc.yaml", False),
            Method("prise", "configs/quickstart/fewshot.yaml", True),
        ],
    ),
    "cpu": Scale(
        root="runs/metaworld_cpu",
        data_dir="data/metaworld_state",
        obs="state",
        pretrain_tasks=("mt45",),
        pretrain_demos=100,
        fewshot_tasks=HELDOUT5,
        pretrain_config="configs/metaworld/pretrain_state.yaml",
        methods=_methods("configs/metaworld", "_state"),
        paper="metaworld",
    ),
    "paper": Scale(
        root="runs/metaworld_paper",
        data_dir="data/metaworld",
        obs="pixels",
        pretrain_tasks=("mt45",),
        pretrain_demos=100,
        fewshot_tasks=HELDOUT5,
        pretrain_config="configs/metaworld/pretrain.yaml",
        methods=_methods("configs/metaworld", ""),
        generate_args=["--compression", "lzf"],
        paper="metaworld",
    ),
}
