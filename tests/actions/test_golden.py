"""Golden outputs: a fixed-seed `PriseModel` forward and `SkillTokenizer` training and relabeling
give the stored values (tests/actions/golden/values.json; rewrite on purpose with
``python tests/actions/golden_cases.py``)."""

from __future__ import annotations

import json

import pytest

from .golden_cases import CASES, GOLDEN

STORED = json.loads(GOLDEN.read_text())


def test_prise_model_losses_and_codes() -> None:
    got, want = CASES["prise_model"](), STORED["prise_model"]
    for key in ("loss_dyn", "loss_act_decode", "loss_vq"):
        assert got[key] == pytest.approx(want[key], rel=1e-4, abs=1e-6), key
    assert got["codes"] == want["codes"] and got["episode_codes"] == want["episode_codes"]


def test_tokenizer_vocabulary_and_relabeling() -> None:
    got, want = CASES["tokenizer"](), STORED["tokenizer"]
    assert got == want
