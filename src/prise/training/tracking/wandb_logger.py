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

from prise.core.atomic_write import write_text_atomic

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
    `prise` from the method, suite, task set and seed (see `prise.training.tracking.run_naming`).

    Args:
        project: wandb project.
        mode: ``auto`` (online when logged in or ``WANDB_MODE=online``, else offline), ``online``,
            ``offline`` or ``disabled``.
        name: run name (default: ``<method>-<suite>-<tasks>-s<seed>``).
        group: run group (default: the run name without the seed, shared by an experiment's seeds).
        save_dir: where wandb writes when no run folder is known (the run folder is used otherwise).
        entity: wandb team or user.
        tags: run tags.
        id: wandb run id (default: a new one, or the run folder's ``wandb_id`` when resuming).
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
        id: str | None = None,
    ) -> None:
        self.project, self.requested_mode, self.entity, self.tags = project, mode, entity, tags
        self.name_given, self.group_given = name, group
        self.mode = resolve_mode(mode)
        extra: dict[str, Any] = {"mode": self.mode} if self.mode != "offline" else {}
        super().__init__(
            name=name,
            save_dir=save_dir,
            project=project,
            offline=self.mode == "offline",
            group=group,
            entity=entity,
            tags=tags,
            id=id,
            **extra,
        )
        # Lightning always passes `anonymous`, which wandb >= 0.19 warns is ignored at every run
        self._wandb_init.pop("anonymous", None)

    def for_run(self, name: str, group: str, folder: Path) -> WandbRunLogger:
        """This logger's settings for one run: named ``name`` in ``group`` (unless set explicitly),
        its files in ``folder``. The wandb run id is kept in ``folder/wandb_id``, so a resumed
        training continues the same wandb run."""
        folder.mkdir(parents=True, exist_ok=True)
        id_file = folder / "wandb_id"
        run_id = id_file.read_text().strip() if id_file.exists() else uuid.uuid4().hex[:8]
        write_text_atomic(id_file, run_id)
        return WandbRunLogger(
            project=self.project,
            mode=self.requested_mode,
            name=self.name_given or name,
            group=self.group_given or group,
            save_dir=str(folder),
            entity=self.entity,
            tags=self.tags,
            id=run_id,
        )
