"""The LIBERO study as data: both protocols of the paper (LIBERO-90 multitask; LIBERO-LONG 5-shot on
its first 8 tasks), their configs, methods and suites; `prise.experiments.plan_builder` makes its jobs."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from prise.core.suites import LIBERO10_FEWSHOT8
from prise.experiments.methods import FEWSHOT_TABLE, Method, methods
from prise.experiments.scales import Scale

DOWNLOAD_HINT = (
    "download LIBERO-90 and LIBERO-10 with LIBERO's `python benchmark_scripts/download_libero_datasets.py "
    "--datasets libero_100` (README.md, 'LIBERO: use the real files') and pass their parent folder as --data"
)


def _libero_methods(kind: str) -> list[Method]:
    c = "configs/libero"
    if kind == "multitask":
        configs = {
            "bc": f"{c}/libero90_bc.yaml",
            "act": f"{c}/libero90_act.yaml",
            "prise": f"{c}/libero90_multitask.yaml",
        }
        return methods(("bc_scratch", "act", "prise"), configs)
    configs = {
        "bc": f"{c}/libero10_bc.yaml",
        "act": f"{c}/libero10_act.yaml",
        "prise": f"{c}/libero10_fewshot.yaml",
    }
    return methods(FEWSHOT_TABLE, configs)


@dataclass
class LiberoScale(Scale):
    """A `Scale` for LIBERO: no demos to generate, a multitask protocol beside the few-shot one.

    Attributes:
        multitask_methods: the LIBERO-90 multitask methods.
        multitask_tasks: the multitask suite (its runs train and evaluate on all of it).
    """

    multitask_methods: Sequence[Method] = field(default_factory=lambda: _libero_methods("multitask"))
    multitask_tasks: Sequence[str] = ("libero_90",)


LIBERO = LiberoScale(
    root="runs/libero",
    data_dir="data/libero",
    obs="pixels",
    pretrain_tasks=("libero_90",),
    pretrain_demos=50,
    fewshot_tasks=LIBERO10_FEWSHOT8,
    pretrain_config="configs/libero/libero90_pretrain.yaml",
    methods=_libero_methods("fewshot"),
    paper="libero10",
    benchmark="libero",
)
