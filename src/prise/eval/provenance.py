"""What a run's numbers came from, written into its results.json (``provenance``).

A result is only checkable when one can tell whether a second run used the same inputs: the
content hashes of its demo files and stage-I checkpoint (not their paths: demos regenerated on
another machine have the same names; the stage I also by its weights and vocabulary,
`prise.eval.stage1_identity`, which a retrained copy in another folder shares), the code commit,
the versions of the packages that decide the numbers, the machine, and every evaluation setting.
`prise-report` compares the ``evaluation`` part between runs and refuses to put runs of different
settings in one table.

    {"data": {"hand-insert-v3.hdf5": "sha256:..."}, "stage1_checkpoint": "sha256:...",
     "stage1_weights": "sha256:...",
     "code": {"commit": "5ed92d1...", "dirty": false}, "versions": {"torch": "2.13.0", ...},
     "machine": {"cpu": "AMD EPYC", "cpu_id": {"cpu family": "23", "model": "49", ...}, "cores": 2, ...},
     "evaluation": {"episodes_per_task": 40, "seed": 1000, "test_episodes_per_task": 40,
                    "test_seed": 2000, "max_steps": null, "agent_options": {}, "envs": {...}}}
"""

from __future__ import annotations

import os
import platform
import subprocess
from collections.abc import Iterable, Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import torch

from prise.core.file_hash import file_hash
from prise.eval.stage1_identity import stage1_weights_hash

# The packages whose versions can move a success rate (simulators, learning code, numerics).
VERSIONED = ("prise", "torch", "lightning", "numpy", "mujoco", "metaworld", "gymnasium", "tokenizers")
REPO = Path(__file__).resolve().parents[3]  # the checkout of an editable install (src layout)


def code_version(repo: Path = REPO) -> dict[str, Any]:
    """The git commit of the code and whether tracked files differ from it (``None``: not a checkout)."""
    try:
        commit = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10
        )
        status = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.TimeoutExpired):
        return {"commit": None, "dirty": None}
    if commit.returncode != 0:
        return {"commit": None, "dirty": None}
    return {"commit": commit.stdout.strip(), "dirty": bool(status.stdout.strip())}


def package_versions(names: Iterable[str] = VERSIONED) -> dict[str, str | None]:
    """Installed version of each package (``None``: not installed)."""
    out: dict[str, str | None] = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def cpu_model() -> str:
    """The CPU's model name (Linux's /proc/cpuinfo, else `platform.processor`)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


# What tells one CPU generation from another where a VM masks the model name ("AMD EPYC" is both
# Zen 2, family 23 model 49, and Zen 3, family 25 model 1, on this project's machines).
CPU_ID_FIELDS = ("vendor_id", "cpu family", "model", "stepping", "microcode")


def cpu_id() -> dict[str, str]:
    """The first CPU's vendor, family, model, stepping and microcode (Linux's /proc/cpuinfo; ``{}``
    elsewhere)."""
    try:
        first = Path("/proc/cpuinfo").read_text().split("\n\n")[0]
    except OSError:
        return {}
    fields = (line.split(":", 1) for line in first.splitlines() if ":" in line)
    found = {key.strip(): value.strip() for key, value in fields}
    return {key: found[key] for key in CPU_ID_FIELDS if key in found}


def machine() -> dict[str, Any]:
    """The CPU (name and id), its cores, torch's thread count and the GPU when one is used."""
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    return {
        "cpu": cpu_model(),
        "cpu_id": cpu_id(),
        "cores": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "gpu": gpu,
    }


def run_provenance(
    demo_files: Iterable[str | Path], stage1_checkpoint: str | Path | None, evaluation: Mapping[str, Any]
) -> dict[str, Any]:
    """The provenance block of a run's results.json.

    Args:
        demo_files: the demo files the run trained on (hashed by content; ``[]`` when it ran from
            a checkpoint alone).
        stage1_checkpoint: the stage-I checkpoint it started from (``None``: none).
        evaluation: every setting of its evaluations (episodes, seeds, step cap, agent options,
            environments); `prise-report` compares these between runs.
    """
    stage1 = weights = None
    if stage1_checkpoint and Path(stage1_checkpoint).is_file():
        stage1, weights = file_hash(stage1_checkpoint), stage1_weights_hash(stage1_checkpoint)
    return {
        "data": {Path(f).name: file_hash(f) for f in sorted(map(str, demo_files))},
        "stage1_checkpoint": stage1,
        "stage1_weights": weights,
        "code": code_version(),
        "versions": package_versions(),
        "machine": machine(),
        "evaluation": dict(evaluation),
    }
