"""The scales of the MetaWorld study (quickstart, cpu, paper): tasks, demos, configs and the
methods of the paper's 5-shot table, and each scale's measured time per run."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from prise.core.suites import HELDOUT5
from prise.experiments.methods import FEWSHOT_TABLE, REPRESENTATION_TABLE, Method, methods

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
    methods: Sequence[Method]  # `prise.experiments.methods.methods` of the scale's configs
    fewshot_demos: int = 5
    # demos generated per held-out task; a run keeps `fewshot_demos` of them, drawn by its seed
    # (`DemoDataModule.demo_seed`; the authors' seeds each draw their own 5). Equal: every seed
    # the same demos.
    fewshot_pool: int = 5
    generate_args: list[str] = field(default_factory=list)
    paper: str | None = None  # the report's paper column (a benchmark of `prise.report.tables.PAPER`)
    # arguments every `prise fit` of the scale gets, stage I and few-shot alike (the same
    # observation for both: a stage-I checkpoint refuses data of other `obs_keys`)
    fit_overrides: list[str] = field(default_factory=list)
    benchmark: str = "metaworld"  # the suite part of run names (`prise.training.tracking.run_naming`)


def _configs(folder: str, suffix: str) -> dict[str, str]:
    """Each policy's config in ``folder`` (PRISE's few-shot config is ``fewshot<suffix>.yaml``)."""
    return {
        "bc": f"{folder}/bc{suffix}.yaml",
        "act": f"{folder}/act{suffix}.yaml",
        "prise": f"{folder}/fewshot{suffix}.yaml",
        "chunk_tokens": f"{folder}/chunk_tokens{suffix}.yaml",
    }


# The CPU study: MT45 state pretraining, the paper's five held-out tasks.
CPU = Scale(
    root="runs/metaworld_cpu",
    data_dir="data/metaworld_state",
    obs="state",
    pretrain_tasks=("mt45",),
    pretrain_demos=100,
    fewshot_tasks=HELDOUT5,
    pretrain_config="configs/metaworld/pretrain_state.yaml",
    methods=methods(FEWSHOT_TABLE, _configs("configs/metaworld", "_state")),
    fewshot_pool=25,
    paper="metaworld",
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
        methods=methods(("bc_scratch", "prise"), _configs("configs/quickstart", "")),
    ),
    "cpu": CPU,
    # The observation diagnostic (issue 32): the CPU study with MetaWorld's partially observable
    # state, the goal position zeroed as its ML benchmarks do (`prise.core.derived_obs`), stage I
    # included. Run for PRISE, PRISE w/o BPE, BC pretrained and BC from scratch (whose 70.6 here
    # against the paper's 17.3 on pixels is what the diagnostic is for) at 2 seeds against the
    # main study.
    "cpu_goal_hidden": replace(
        CPU,
        root="runs/metaworld_cpu_goal_hidden",
        fit_overrides=["--data.init_args.obs_keys={state: state_goal_hidden}"],
    ),
    # The representations on one harness (issue 33): the CPU study's data, stage Is and protocol,
    # and its root, so its PRISE runs and stage Is are the main study's.
    "cpu_representations": replace(
        CPU, methods=methods(REPRESENTATION_TABLE, _configs("configs/metaworld", "_state"))
    ),
    "paper": Scale(
        root="runs/metaworld_paper",
        data_dir="data/metaworld",
        obs="pixels",
        pretrain_tasks=("mt45",),
        pretrain_demos=100,
        fewshot_tasks=HELDOUT5,
        pretrain_config="configs/metaworld/pretrain.yaml",
        methods=methods(FEWSHOT_TABLE, _configs("configs/metaworld", "")),
        generate_args=["--compression", "lzf"],
        fewshot_pool=25,
        paper="metaworld",
    ),
}
