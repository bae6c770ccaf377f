"""`WandbRunLogger`: wandb that never needs the network unless you ask for it.

Runs are written offline (``<run dir>/wandb/offline-run-*``, upload later with ``wandb sync``)
unless you are logged in (``wandb login`` or ``WANDB_API_KEY``) or set ``WANDB_MODE=online``.
"""

from __future__ import annotations

import netrc
import os
import uuid
from pathlib import Path
from typing import Any, Literal

from lightning.pytorch.loggers import WandbLogger

from prise.atomic_write import write_text_atomic

WANDB_HOST = "api.wandb.ai"


def logged_in() -> bool:
    """Whether wandb has credentials here (without asking the network)."""
    if os.environ.get("WANDB_API_KEY"):
        return True
    try:
        return netrc.netrc().authenticators(WANDB_HOST) is not None
    except (FileNotFoundError, netrc.NetrcParseError, OSError):
        return False


def resolve_mode(mode: str) -> str:
    """``auto`` -> ``WANDB_MODE`` if set, else ``online`` when logged in, else ``offline``."""
    if mode != "auto":
        return mode
    env = os.environ.get("WANDB_MODE")
    if env:
        return "offline" if env == "dryrun" else env
    return "online" if logged_in() else "offline"


class WandbRunLogger(WandbLogger):
    """A `WandbLogger` that is offline by default. Its run name and group are filled in by
    `prise` from the method, suite, task set and seed (see `prise.tracking.run_naming`).

    Args:
        project: wandb project.
        mode: ``auto`` (online when logged in or ``WANDB_MODE=online``, else offline), ``online``,
            ``offline`` or ``disabled``.
        name: run name (default: ``<method>-<suite>-<tasks>-s<seed>``).
        group: run group (default: the run name without the seed, shared by an experiment's seeds).
        save_dir: where wandb writes when no run folder is known (the run folder is used otherwise).
        entity: wandb team or user.
        tags: run tags.
    """

    def __init__(
        self,
        project: str = "prise",
        mode: Literal["auto", "online", "offline", "disabled"] = "auto",
        name: str | None = None,
        group: str | None = None,
        save_dir: str = "runs",
        entity: str | None = None,
        tags: list[str] | None = None,
    ) -> None:
        self.mode = resolve_mode(mode)
        extra: dict[str, Any] = {"mode": self.mode} if self.mode != "offline" else {}
        super().__init__(
            name=name, save_dir=save_dir, project=project, offline=self.mode == "offline",
            group=group, entity=entity, tags=tags, **extra,
        )  # fmt: skip
        self.name_given, self.group_given = name is not None, group is not None

    def set_run(self, name: str, group: str, folder: Path) -> None:
        """Name the run and keep its files in ``folder`` (before the run starts). The wandb run id
        is kept in ``folder/wandb_id``, so a resumed training continues the same wandb run."""
        if self._experiment is not None:
            return
        if not self.name_given:
            self._wandb_init["name"] = name
        if not self.group_given:
            self._wandb_init["group"] = group
        folder.mkdir(parents=True, exist_ok=True)
        id_file = folder / "wandb_id"
        if self._id is None:
            self._id = id_file.read_text().strip() if id_file.exists() else uuid.uuid4().hex[:8]
            write_text_atomic(id_file, self._id)
        self._wandb_init.update(dir=str(folder), id=self._id)
        self._save_dir = str(folder)
