"""notebooks/skills.ipynb runs top to bottom (nbclient) on a tiny finished run and shows its plots."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from prise.actions.skill_tokenizer import SkillTokenizer
from prise.policies.prise.skill_policy import SkillPolicy
from prise.report.tables import report
from tests.builders import fit_with_rollouts, stage1_checkpoint

NOTEBOOK = Path(__file__).parents[1] / "notebooks" / "skills.ipynb"


@pytest.mark.slow
def test_skills_notebook_executes_on_a_finished_run(stage1_run, pretrain_data: Path, tmp_path: Path) -> None:
    trainer, _ = stage1_run
    run = Path(trainer.log_dir)
    fewshot = fit_with_rollouts(
        SkillPolicy(stage1_checkpoint(stage1_run), mode="fewshot", lr=1e-3), pretrain_data, tmp_path
    )
    nb = nbformat.read(NOTEBOOK, as_version=4)
    # an ablation's other value: the run copied there (the notebook reads, never trains)
    ablations = tmp_path / "ablations"
    shutil.copytree(fewshot.log_dir, ablations / "vocab_size-100" / "fewshot" / Path(fewshot.log_dir).name)
    os.environ.update(
        PRISE_RUN=str(run),
        PRISE_FEWSHOT_RUNS=str(Path(fewshot.log_dir).parent),
        PRISE_ABLATION="vocab_size",
        PRISE_ABLATIONS=str(ablations),
    )
    try:
        NotebookClient(
            nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOK.parent)}}
        ).execute()
    finally:
        for key in ("PRISE_RUN", "PRISE_FEWSHOT_RUNS", "PRISE_ABLATION", "PRISE_ABLATIONS"):
            del os.environ[key]
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    text = "".join(o.get("text", "") for o in outputs)
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    tokenizer = SkillTokenizer.load(run / "skill_vocabulary.json")
    assert f"{len(tokenizer)} tokens over {tokenizer.num_codes} codes" in text
    assert "most used tokens" in text and "| PRISE |" in text
    assert "code collapse zeta = " in text and "logged at the end of stage I: None" not in text
    assert "| PRISE | " in text and "IQM (best)" in text  # rliable's aggregates of the runs
    # the same statistics as prise-report over the same folder, digit for digit (same replications)
    statistics = next(o["text"] for o in outputs if "IQM (best)" in o.get("text", ""))
    assert statistics.strip() in report([Path(fewshot.log_dir).parent], paper="metaworld")
    assert "Ablation `vocab_size`" in text and "\n| 100 | " in text and "\n| 200 | " in text
    # lengths, decoded skills, usage, usage over training, success curves, intervals, the ablation
    per_cell = [
        sum("image/png" in o.get("data", {}) for o in c.outputs) for c in nb.cells if c.cell_type == "code"
    ]
    assert len(images) >= 7, f"images per code cell: {per_cell}"
