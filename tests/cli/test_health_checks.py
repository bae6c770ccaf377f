"""Stage I and II say what they made (codes used, vocabulary reached of asked, tokens per step,
zeta) and warn, with what to try, when it is not what was asked; settings that cannot work are
refused before training (docs/RELIABILITY.md)."""

from __future__ import annotations

import json
import logging
import sys
from pathlib import Path

import pytest

from prise.cli.main import main as prise_main
from prise.training.callbacks.vocabulary_health import health_warnings
from tests.builders import fit_args
from tests.cli.test_bad_inputs import CONFIGS


def _pretrain(data: Path, root: Path, *more: str, vocab_size: int = 20) -> list[str]:
    tokenization = {
        "class_path": "prise.training.callbacks.skill_tokenization.SkillTokenization",
        "init_args": {"vocab_size": vocab_size, "min_frequency": 2},
    }
    callbacks = f"--trainer.callbacks=[{json.dumps(tokenization)}]"
    return fit_args(CONFIGS / "pretrain_state.yaml", data, root, "--trainer.max_steps=3", callbacks, *more)


def _run(args: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]):
    monkeypatch.setattr(sys, "argv", ["prise", *args])
    code = prise_main()
    out = capsys.readouterr()
    return code, out.out, out.err


def test_a_collapsed_codebook_and_a_short_vocabulary_are_said(
    state_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    args = _pretrain(state_data, tmp_path / "runs", "--model.init_args.network.num_codes=1", vocab_size=1000)
    said: list[str] = []  # what Lightning logs (its handler writes to the stream it found at import)
    handler = logging.Handler()
    handler.emit = lambda record: said.append(record.getMessage())  # type: ignore[method-assign]
    logging.getLogger("lightning.pytorch").addHandler(handler)
    try:
        code, out, err = _run(args, monkeypatch, capsys)
    finally:
        logging.getLogger("lightning.pytorch").removeHandler(handler)
    assert code == 0, err
    summary = next(line for line in out.splitlines() if line.startswith("stage I + II: "))
    assert summary.startswith("stage I + II: 1 of 1 codes used; vocabulary ") and "of 1000 asked" in summary
    assert "tokens per step; zeta " in summary
    assert "prise: warning: num_codes=1: every step gets the same code" in err
    assert "prise: warning: the vocabulary reached " in err and "of the 1000 tokens asked" in err
    assert not [m for m in said if "`weights_only` was not set" in m]  # stage II's save says what it saves


def test_the_warnings_follow_the_numbers() -> None:
    stats = {"codes_used": 3, "num_codes": 10, "vocab_size": 190, "trajectories": 8}
    (collapsed,) = health_warnings(stats, asked=200)
    assert collapsed.startswith("the codebook collapsed: stage I used 3 of its 10 codes")
    assert health_warnings(stats | {"codes_used": 5}, asked=200) == []  # half the codes: fine
    assert health_warnings(stats | {"codes_used": 9, "vocab_size": 90}, asked=200)[0].startswith(
        "the vocabulary reached 90 of the 200"
    )


@pytest.mark.parametrize(
    ("more", "vocab_size", "expected"),
    [
        ((), 5, "SkillTokenization vocab_size=5 is below num_codes=10"),
        (("--data.init_args.future=0",), 20, "data.init_args.future=0 with model.init_args.dynamics=true"),
    ],
    ids=["vocab_below_codes", "future_0_with_dynamics"],
)
def test_settings_that_cannot_work_are_refused_before_training(
    more: tuple[str, ...],
    vocab_size: int,
    expected: str,
    state_data: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, _, err = _run(
        _pretrain(state_data, tmp_path / "runs", *more, vocab_size=vocab_size), monkeypatch, capsys
    )
    last = err.strip().splitlines()[-1]
    assert code == 1 and last.startswith("prise: error: ") and expected in last, last
    assert not list((tmp_path / "runs").rglob("*.ckpt"))  # nothing trained
