"""Every data config in configs/data parses against `DemoDataModule`'s signature and builds it."""

from __future__ import annotations

from pathlib import Path

import pytest
from jsonargparse import ArgumentParser
from lightning.pytorch import LightningDataModule

from prise.data.datamodule import DemoDataModule

CONFIGS = sorted((Path(__file__).parents[1] / "configs" / "data").glob("*.yaml"))


@pytest.mark.parametrize("config", CONFIGS, ids=[c.stem for c in CONFIGS])
def test_data_config_instantiates(config: Path) -> None:
    parser = ArgumentParser()
    parser.add_subclass_arguments(LightningDataModule, "data")
    cfg = parser.parse_args(["--data", str(config)])
    dm = parser.instantiate_classes(cfg).data
    assert isinstance(dm, DemoDataModule)
    assert dm.history == 10 and dm.future == 3 and dm.obs_keys


def test_unknown_option_is_rejected(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("class_path: prise.data.datamodule.DemoDataModule\ninit_args:\n  histroy: 3\n")
    parser = ArgumentParser(exit_on_error=False)
    parser.add_subclass_arguments(LightningDataModule, "data")
    with pytest.raises(Exception, match="histroy"):
        parser.parse_args(["--data", str(bad)])
