"""A stage I as the study's archive keeps it (`prise.study.stage1_archive`) is the same stage I to
everything that reads one: the stage-III modules, `prise tokenize`, the weights hash results.json
names."""

from __future__ import annotations

from pathlib import Path

import torch

from prise.eval.stage1_identity import stage1_weights_hash
from prise.policies.act.policy import ActPolicy
from prise.policies.prise.skill_policy import SkillPolicy
from prise.study.stage1_archive import RESUME_ONLY, archived_stage1
from prise.training.tokenize_checkpoint import tokenize
from tests.builders import stage1_checkpoint

ACT = {"hidden_dim": 32, "style_dim": 8, "encoder_layers": 1, "decoder_layers": 1, "heads": 2}


def _state(build, path: Path) -> dict[str, torch.Tensor]:
    torch.manual_seed(0)  # the heads stage III adds start alike
    return build(str(path)).state_dict()


def test_an_archived_stage_i_is_the_same_stage_i_to_what_reads_it(stage1_run, tmp_path: Path) -> None:
    original = Path(stage1_checkpoint(stage1_run))
    slim = tmp_path / "archive" / "prise_stage1.ckpt"
    slim.parent.mkdir()
    slim.write_bytes(archived_stage1(original))
    assert not set(RESUME_ONLY) & set(torch.load(slim, weights_only=True))
    assert RESUME_ONLY[0] in torch.load(original, weights_only=False)  # there was something to drop
    assert slim.stat().st_size < original.stat().st_size / 2  # Adam's two moments per weight went
    assert stage1_weights_hash(slim) == stage1_weights_hash(original)
    for build in (
        lambda p: SkillPolicy(p, mode="fewshot"),
        lambda p: ActPolicy(p, chunk_size=1, **ACT),  # a frozen stage-I encoder, as ACT pretrained
    ):
        ours, theirs = _state(build, slim), _state(build, original)
        assert ours.keys() == theirs.keys()
        assert all(torch.equal(ours[k], theirs[k]) for k in ours)
    # stage II again on its demos (the vocabulary ablation): the same vocabulary from either file
    _, from_slim = tokenize(slim, 14, min_frequency=2, out=tmp_path / "slim-vocab14.ckpt")
    _, from_original = tokenize(original, 14, min_frequency=2, out=tmp_path / "original-vocab14.ckpt")
    assert from_slim.pop("stage1_checkpoint") == str(slim)  # the stats name the file they read
    assert from_original.pop("stage1_checkpoint") == str(original)
    assert from_slim == from_original and from_slim["vocab_size"] == 14
