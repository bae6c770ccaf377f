"""Every config in configs/ parses against the signatures it names, and `--print_config` works."""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path

import pytest
import yaml

from prise.cli import cli_main

CONFIGS = sorted((Path(__file__).parents[1] / "configs").rglob("*.yaml"))


@pytest.mark.parametrize("config", CONFIGS, ids=[str(c.relative_to(c.parents[1])) for c in CONFIGS])
def test_print_config(config: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        cli_main(["fit", "--config", str(config), "--print_config"])
    assert done.value.code in (0, None)
    printed = yaml.safe_load(capsys.readouterr().out)
    given = yaml.safe_load(config.read_text())
    assert printed["model"]["class_path"].endswith(given["model"]["class_path"].split(".")[-1])
    assert printed["data"]["init_args"]["tasks"] == given["data"]["init_args"]["tasks"]
    # Every model option is spelled out, defaults included: the printed config is the full record.
    module, _, name = printed["model"]["class_path"].rpartition(".")
    signature = inspect.signature(getattr(importlib.import_module(module), name))
    assert set(printed["model"]["init_args"]) == set(signature.parameters) - {"self"}


def test_unknown_option_names_itself(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    text = (Path(__file__).parents[1] / "configs" / "metaworld" / "pretrain_state.yaml").read_text()
    bad.write_text(text.replace("history: 10", "histroy: 10"))
    with pytest.raises(SystemExit) as done:
        cli_main(["fit", "--config", str(bad), "--print_config"])
    assert done.value.code != 0
    assert "histroy" in capsys.readouterr().err
