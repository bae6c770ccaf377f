"""Every config in configs/ parses against the signatures it names, and `--print_config` works.

Experiment files are composed (`config: <parent>.yaml`); the pieces they include (common/, data*)
are checked through the experiments that reach them."""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path

import pytest
import yaml

from prise.cli.fit import cli_main

CONFIGS = Path(__file__).parents[2] / "configs"
ALL = sorted(CONFIGS.rglob("*.yaml"))
# experiments name their runs' folder; a file at the top (configs/libero90.yaml) is an entry point
EXPERIMENTS = [c for c in ALL if "experiment" in yaml.safe_load(c.read_text()) or c.parent == CONFIGS]
LINKED = {"self", "data_spec"}  # data_spec is linked from the datamodule, never written in a config


def _class(path: str) -> type:
    module, _, name = path.rpartition(".")
    return getattr(importlib.import_module(module), name)


def _chain(config: Path) -> list[Path]:
    """The file and every file it includes, parent last."""
    out = [config]
    while parent := yaml.safe_load(out[-1].read_text()).get("config"):
        out.append((out[-1].parent / parent).resolve())
    return out


@pytest.mark.parametrize("config", EXPERIMENTS, ids=[str(c.relative_to(CONFIGS)) for c in EXPERIMENTS])
def test_print_config(config: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        cli_main(["fit", "--config", str(config), "--print_config"])
    assert done.value.code in (0, None)
    printed = yaml.safe_load(capsys.readouterr().out)
    model = next(m for c in _chain(config) if (m := yaml.safe_load(c.read_text()).get("model")))
    experiment = next(e for c in _chain(config) if (e := yaml.safe_load(c.read_text()).get("experiment")))
    assert printed["model"]["class_path"] == model["class_path"]
    assert printed["experiment"] == experiment  # every experiment names its runs' folder
    # Every model option is spelled out, defaults included: the printed config is the full record.
    signature = inspect.signature(_class(printed["model"]["class_path"]))
    assert set(printed["model"]["init_args"]) == set(signature.parameters) - LINKED
    for part in [printed["data"], *printed["trainer"]["callbacks"], *printed["trainer"]["logger"]]:
        cls = _class(part["class_path"])  # every class path resolves, every argument is its own
        assert set(part.get("init_args", {})) <= set(inspect.signature(cls).parameters)
    assert (
        printed["trainer"]["logger"][0]["class_path"].endswith("CSVLogger")
        and printed["checkpoint"]["save_last"]
    )


def test_every_piece_is_used() -> None:
    reached = {p for c in EXPERIMENTS for p in _chain(c)}
    assert {c.resolve() for c in ALL} == reached


def test_variants_are_overrides(capsys: pytest.CaptureFixture[str]) -> None:
    """PRISE without BPE is the few-shot config with one flag, not a file of its own."""
    with pytest.raises(SystemExit):
        cli_main(
            [
                "fit",
                "--config",
                str(CONFIGS / "metaworld/fewshot_state.yaml"),
                "--model.init_args.vocabulary=codes",
                "--print_config",
            ]
        )
    printed = yaml.safe_load(capsys.readouterr().out)
    assert printed["model"]["init_args"]["vocabulary"] == "codes"


def _printed(config: str, capsys: pytest.CaptureFixture[str]) -> dict:
    with pytest.raises(SystemExit):
        cli_main(["fit", "--config", str(CONFIGS / config), "--print_config"])
    return yaml.safe_load(capsys.readouterr().out)


@pytest.mark.parametrize(
    "config",
    [
        "metaworld/fewshot.yaml",
        "metaworld/bc.yaml",
        "metaworld/act.yaml",
        "metaworld/fewshot_state.yaml",
        "metaworld/bc_state.yaml",
        "metaworld/act_state.yaml",
        "libero/libero10_fewshot.yaml",
        "libero/libero10_act.yaml",
        "libero/libero10_bc.yaml",
    ],
)
def test_fewshot_configs_have_the_paper_protocol_shape(
    config: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """40 episodes per evaluation, 10 evaluations evenly over the run; the paper's budget at paper scale."""
    printed = _printed(config, capsys)
    (rollouts,) = [
        c for c in printed["trainer"]["callbacks"] if c["class_path"].endswith("RolloutEvaluation")
    ]
    steps, every = printed["trainer"]["max_steps"], rollouts["init_args"]["every_n_steps"]
    assert rollouts["init_args"]["episodes_per_task"] == 40 and steps == 10 * every
    assert printed["checkpoint"]["every_n_train_steps"] == every  # one checkpoint per evaluation
    if "state" not in config:  # paper scale: 30,000 steps, lr 1e-4, batch 128 (MetaWorld) / 64 (LIBERO)
        assert steps == 30_000 and printed["model"]["init_args"]["lr"] == 1e-4
        assert printed["data"]["init_args"]["batch_size"] == (64 if "libero" in config else 128)
    if "libero" in config:  # one policy per LIBERO-LONG task, its 5 demos' frames in memory
        assert (
            len(printed["data"]["init_args"]["tasks"]) == 1 and printed["data"]["init_args"]["cache_images"]
        )


@pytest.mark.parametrize(
    "config", ["libero/libero90_multitask.yaml", "libero/libero90_act.yaml", "libero/libero90_bc.yaml"]
)
def test_libero90_multitask_configs_evaluate_the_last_checkpoint_once(
    config: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """The paper's LIBERO-90 protocol: 20 rollouts per task of the last checkpoint (one
    evaluation, at the end of fit, so each task's environments are built once per run)."""
    printed = _printed(config, capsys)
    (rollouts,) = [
        c for c in printed["trainer"]["callbacks"] if c["class_path"].endswith("RolloutEvaluation")
    ]
    assert rollouts["init_args"]["episodes_per_task"] == 20 and rollouts["init_args"]["every_n_epochs"] == 0
    assert rollouts["init_args"]["every_n_steps"] == 0 and printed["data"]["init_args"]["tasks"] == [
        "libero_90"
    ]
    assert not printed["data"]["init_args"]["cache_images"]  # tens of GB: read through the page cache


def test_paper_scale_configs_have_the_paper_sizes(capsys: pytest.CaptureFixture[str]) -> None:
    metaworld = _printed("metaworld/pretrain.yaml", capsys)
    network = metaworld["model"]["init_args"]["network"]
    assert network["latent_dim"] == 64 and network["decoder_hidden"] == 1024
    assert network["encoders"] == {"corner_rgb": "drq", "proprio": "linear"}
    assert metaworld["data"]["init_args"]["task_embedding"] == "none"  # MetaWorld: no language input
    libero = _printed("libero/libero90_pretrain.yaml", capsys)["model"]["init_args"]
    assert libero["network"]["decoder"] == "gmm" and libero["network"]["decoder_hidden"] == 1024
    assert libero["beta"] == 0.01


def test_unknown_option_names_itself(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"config: {CONFIGS / 'metaworld' / 'pretrain_state.yaml'}\ndata.init_args.histroy: 10\n")
    with pytest.raises(SystemExit) as done:
        cli_main(["fit", "--config", str(bad), "--print_config"])
    assert done.value.code != 0
    assert "histroy" in capsys.readouterr().err


def test_the_design_cards_libero_command_is_stage_one_on_libero_90(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """`prise fit --config configs/libero90.yaml` (README, DESIGN.md) is LIBERO-90's pretraining."""
    with pytest.raises(SystemExit):
        cli_main(["fit", "--config", str(CONFIGS / "libero90.yaml"), "--print_config"])
    printed = yaml.safe_load(capsys.readouterr().out)
    assert printed["model"]["class_path"].endswith("PrisePretraining")
    assert printed["data"]["init_args"]["tasks"] == ["libero_90"]
    assert printed["experiment"] == "libero90_pretrain"
