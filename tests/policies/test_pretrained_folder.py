"""Hub-ready policies: `prise export` writes config.json + model.safetensors + the vocabulary; the
folder evaluates to the same success as its checkpoint on the same episodes with the checkpoint
and the stage-I file gone, loads without unpickling anything, refuses classes that are not ours,
and goes up to a Hub (here a local folder standing in for the network) and back."""

from __future__ import annotations

import json
import pickle
import shutil
import sys
from pathlib import Path

import pytest
import torch
from huggingface_hub import HfApi

from prise.cli.main import main as prise_main
from prise.policies.loading import load_policy
from prise.policies.pretrained_folder import (
    CONFIG,
    VOCABULARY,
    WEIGHTS,
    PretrainedFolderError,
    from_pretrained,
    push_to_hub,
)
from tests.builders import QUICK_ROLLOUTS, stage1_checkpoint
from tests.policies.test_self_contained import _args


def _prise(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = prise_main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def _evaluation(out: str) -> dict:
    written = Path(out.strip().splitlines()[-1].removeprefix("written: "))
    return json.loads(written.read_text())["evaluations"][0]["tasks"]


class LocalHub(HfApi):
    """The Hub's two calls a push makes, into a local folder (no network here); a pull is the
    repo's folder, as `snapshot_download` would give it."""

    def __init__(self, root: Path) -> None:
        super().__init__()
        self.root = root

    def create_repo(self, repo_id: str, **kwargs) -> str:
        (self.root / repo_id).mkdir(parents=True, exist_ok=kwargs.get("exist_ok", False))
        return repo_id

    def upload_folder(self, folder_path: str, repo_id: str, **kwargs) -> str:
        shutil.copytree(folder_path, self.root / repo_id, dirs_exist_ok=True)
        return f"local://{repo_id}"


@pytest.mark.slow
def test_an_exported_policy_evaluates_as_its_checkpoint_without_it(
    stage1_run, pretrain_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.chdir(tmp_path)
    stage1 = tmp_path / "stage1.ckpt"
    shutil.copy(stage1_checkpoint(stage1_run), stage1)
    monkeypatch.setattr(sys, "argv", ["prise", "fit", *_args(pretrain_data, stage1, tmp_path / "runs")])
    assert prise_main() == 0
    ckpt = tmp_path / "runs" / "prise-metaworld-reach-s0" / "checkpoints" / "last.ckpt"
    episodes = [*QUICK_ROLLOUTS, "--seed", "7", "--max_steps", "40"]
    code, out, err = _prise(["eval", "--ckpt_path", str(ckpt), *episodes], capsys)
    assert code == 0, err
    by_checkpoint = _evaluation(out)

    folder = tmp_path / "exported"
    code, out, err = _prise(["export", "--ckpt_path", str(ckpt), "--out", str(folder)], capsys)
    assert code == 0, err
    assert {p.name for p in folder.iterdir()} == {CONFIG, WEIGHTS, VOCABULARY, "README.md"}
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    code, _, err = _prise(["export", "--ckpt_path", str(ckpt), "--out", str(folder)], capsys)
    assert code == 1 and f"{folder}: exists" in err.strip().splitlines()[-1]
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before  # never written into

    original = load_policy(ckpt)[0].state_dict()
    stage1.unlink()  # neither the stage-I file nor the checkpoint is needed any more
    shutil.rmtree(ckpt.parent)

    def no_pickles(*args, **kwargs):
        raise AssertionError("a policy folder was unpickled")

    with monkeypatch.context() as guard:  # loading reads JSON and safetensors only
        for owner, name in ((pickle, "load"), (pickle, "loads"), (torch, "load")):
            guard.setattr(owner, name, no_pickles)
        loaded = from_pretrained(folder)
    assert [t.name for t in loaded.eval_tasks] == ["reach-v3"]
    weights = loaded.state_dict()
    assert weights.keys() == original.keys() and all(torch.equal(weights[k], original[k]) for k in original)
    code, out, err = _prise(["eval", "--pretrained", str(folder), *episodes], capsys)
    assert code == 0, err
    assert _evaluation(out) == by_checkpoint  # same episodes: the same successes and lengths

    hub = tmp_path / "hub"
    assert push_to_hub(folder, "me/prise-reach", api=LocalHub(hub)) == "local://me/prise-reach"
    assert (hub / "me" / "prise-reach" / WEIGHTS).read_bytes() == before[WEIGHTS]


def test_a_folder_naming_a_class_not_ours_is_refused(tmp_path: Path) -> None:
    (tmp_path / CONFIG).write_text(
        json.dumps({"format": 1, "prise_module": "os.system", "hyper_parameters": {"command": "true"}})
    )
    with pytest.raises(PretrainedFolderError, match=r"'os.system' is not a prise policy class"):
        from_pretrained(tmp_path)
    (tmp_path / CONFIG).write_text("{")
    with pytest.raises(PretrainedFolderError, match=rf"{CONFIG}: not JSON"):
        from_pretrained(tmp_path)
