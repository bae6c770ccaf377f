"""The probe's scratch folder (bench/reliability_probe.py): real demo files of reach-v3, one of them
renamed for push-v3, broken copies (NaN, a wider action, not HDF5), a tiny stage-I run, a pixel
file, a partial LIBERO suite and results.json files, each a careless user's input."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

BIN = Path(sys.executable).parent
ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs" / "metaworld"
TASK, OTHER = "reach-v3", "push-v3"
LIBERO10 = "KITCHEN_SCENE3_turn_on_the_stove_and_put_the_moka_pot_on_it"


def run_tool(argv: list[str], cwd: Path, timeout: int = 300) -> tuple[int, str]:
    tool, *rest = argv
    env = os.environ | {"WANDB_MODE": "offline", "WANDB_SILENT": "true", "PRISE_DEBUG": ""}
    done = subprocess.run(
        [str(BIN / tool), *rest], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env
    )
    return done.returncode, done.stdout + done.stderr


def user_files(root: Path) -> dict[str, str]:
    """Every user-made file under ``root`` (what the tools write themselves, runs/ aside)."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file() and not {"runs", "study"} & set(p.relative_to(root).parts) and ".lock" not in p.name
    }


def fit_argv(config: str, data: Path, *more: str) -> list[str]:
    return [
        "prise",
        "fit",
        "--config",
        str(CONFIGS / config),
        f"--data.init_args.data_dir={data}",
        f"--data.init_args.tasks=[{TASK}]",
        "--trainer.max_steps=2",
        "--trainer.max_epochs=1",
        *more,
    ]


def _demo_file(src: Path, dst: Path, edit: str | None = None) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(src, dst)
    if edit is None:
        return
    with h5py.File(dst, "r+") as f:
        actions = f["data/demo_0/actions"]
        if edit == "nan":
            values = actions[()]
            values[0, 0] = np.nan
            actions[...] = values
        elif edit == "wide":
            values = actions[()]
            del f["data/demo_0/actions"]
            f["data/demo_0/actions"] = np.concatenate([values, values[:, :1]], axis=1)


def prepare(s: Path) -> None:
    """Demos of two tasks (the second renamed for another task), a tiny stage I, broken files."""
    data = s / "data"
    code, out = run_tool(["prise-data", "metaworld", "--tasks", TASK, "--demos", "2", "--out", str(data)], s)
    assert code == 0, out
    reach = data / f"{TASK}_demo.hdf5"
    _demo_file(reach, data / f"{OTHER}_demo.hdf5")  # holds reach, named push
    _demo_file(reach, s / "twice" / "a" / f"{TASK}_demo.hdf5")
    _demo_file(reach, s / "twice" / "b" / f"{TASK}_demo.hdf5")
    _demo_file(reach, s / "nan" / f"{TASK}_demo.hdf5", "nan")
    _demo_file(reach, s / "wide" / f"{TASK}_demo.hdf5", "wide")
    (s / "junk").mkdir()
    (s / "junk" / f"{TASK}_demo.hdf5").write_bytes(b"not an hdf5 file")
    (s / "junk.ckpt").write_bytes(b"not a checkpoint")
    (s / "notes.md").write_text("my own notes\n")
    fit = fit_argv("pretrain_state.yaml", data, f"--trainer.default_root_dir={s / 'runs'}")
    code, out = run_tool(fit, s)
    assert code == 0, out[-3000:]
    (stage1,) = (s / "runs").glob("*/checkpoints/prise_stage1.ckpt")
    shutil.copy(stage1, s / "stage1.ckpt")
    (s / "truncated.ckpt").write_bytes(stage1.read_bytes()[:5000])
    code, out = run_tool(
        [
            "prise-data",
            "metaworld",
            "--tasks",
            TASK,
            "--demos",
            "1",
            "--obs",
            "pixels",
            "--size",
            "32",
            "--out",
            str(s / "pixels"),
        ],
        s,
    )
    assert code == 0, out
    (s / "bad_key.yaml").write_text(
        f"config: {CONFIGS / 'bc_state.yaml'}\nmodel:\n  init_args:\n    nonsense: 1\n"
    )
    (s / "small_vocab.yaml").write_text(
        "trainer.callbacks:\n  - class_path: prise.training.callbacks.skill_tokenization.SkillTokenization\n"
        "    init_args: {vocab_size: 5}\n"
    )
    (s / "long_eval.yaml").write_text(
        "trainer.callbacks:\n  - class_path: prise.training.callbacks.rollout_evaluation.RolloutEvaluation\n"
        "    init_args: {episodes_per_task: 1, max_steps: 600}\n"
    )
    task = {"success_rate": 0.5, "successes": 1, "episodes": 2, "mean_length": 9.0}
    result = {
        "version": 1, "method": "bc", "seed": 0, "tasks": [TASK], "episodes_per_task": 2,
        "eval_seed": 1000, "finished": True,
        "evaluations": [{"epoch": 0, "step": 10, "mean_success": 0.5, "tasks": {TASK: task}}],
    }  # fmt: skip
    for name, rate in (("good_results", 0.5), ("impossible", 7.5)):
        result["evaluations"][0]["tasks"][TASK]["success_rate"] = rate
        (s / name / "run" / "eval").mkdir(parents=True)
        (s / name / "run" / "eval" / "results.json").write_text(json.dumps(result))
    sys.path.insert(0, str(ROOT))
    from tests.conftest import write_libero_file  # LIBERO's layout, as the tests write it

    write_libero_file(s / "libero" / "libero_10" / f"{LIBERO10}_demo.hdf5", lengths=[5])
    (s / "bad_results" / "run" / "eval").mkdir(parents=True)
    (s / "bad_results" / "run" / "eval" / "results.json").write_text('{"method": "bc"')
