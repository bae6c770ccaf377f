"""A MetaWorld set that went out to LeRobot trains PRISE end to end, both ways in: stage I + II on
the files `prise-data lerobot import` made of it, then 5-shot stage III with rollouts in MetaWorld
on the LeRobot folder itself as ``data_dir`` (its envs rebuilt from the export's record)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from prise.cli.data import main as prise_data
from prise.cli.main import main as prise_main
from prise.training.tracking.run_naming import STAGE1_CKPT
from tests.builders import end_rollouts

CONFIGS = Path(__file__).parents[2] / "configs" / "metaworld"


def _fit(config: str, data: Path, root: Path, tasks: str, *more: str) -> None:
    args = [
        "fit", "--config", str(CONFIGS / config), f"--data.init_args.data_dir={data}",
        f"--data.init_args.tasks={tasks}", "--data.init_args.task_embedding=minilm",
        "--data.init_args.val_fraction=0", f"--trainer.default_root_dir={root}", "--trainer.max_steps=3",
        "--checkpoint.every_n_train_steps=0", *more,
    ]  # fmt: skip
    sys.argv = ["prise", *args]
    assert prise_main() == 0


@pytest.mark.slow
def test_an_imported_metaworld_set_pretrains_and_few_shots_with_rollouts(
    state_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("PRISE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(sys, "argv", sys.argv)
    exported, imported, root = tmp_path / "lerobot", tmp_path / "imported", tmp_path / "runs"
    assert prise_data(["lerobot", "export", str(state_data), "--out", str(exported)]) == 0
    assert prise_data(["lerobot", "import", str(exported), "--out", str(imported)]) == 0
    _fit("pretrain_state.yaml", imported, root, "[reach-v3,drawer-close-v3]")  # stage II as a callback
    (stage1,) = root.glob(f"pretrain-*/checkpoints/{STAGE1_CKPT}")
    rollouts = json.dumps(end_rollouts(max_steps=20, test_episodes_per_task=0))
    _fit(
        "fewshot_state.yaml", exported, root, "[reach-v3]", f"--model.init_args.pretrained={stage1}",
        f"--trainer.callbacks=[{rollouts}]",
    )  # fmt: skip
    (results,) = root.glob("prise-*reach*/eval/results.json")
    evaluation = json.loads(results.read_text())["evaluations"][-1]
    assert evaluation["tasks"]["reach-v3"]["episodes"] == 2  # rolled out in MetaWorld's reach-v3
