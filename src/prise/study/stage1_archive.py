"""A finished stage I as a study's archive keeps it: its checkpoint without optimizer and loop state.

Every method of a seed starts from that seed's stage I. On a fresh machine, an archive without it
means retraining each seed's stage I before any run can start: 27-74 min on one core here (the
records' ``timing.json``, and the retrains of 2026-12-23). A stage I retrained at another thread
count is also another model (``results/bench/stage1-threads-s0-2026-12-18/``), and one that was
resumed mid-study can be reproduced only with the code that resumed it. So the archive keeps the
stage I itself: its weights, hyperparameters, datamodule settings and skill vocabulary. These are
what the stage-III modules (`prise.actions.prise.stage1_record`), ``prise tokenize`` and the
pretraining demos' datamodule read, and what `prise.eval.stage1_identity.weights_hash` names. The
CPU study's network (about 700k float32 weights) gives 2.8 MB; the full file, with Adam's moments,
8.4 MB.

A restored stage I counts as trained: the study skips it, and every run on that seed reads it.
It cannot be resumed, since its optimizer state is not kept; it is finished, so nothing needs to.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

# the parts of a Lightning checkpoint that only resuming reads (the optimizer's moments, the loops'
# progress, callbacks' state: checkpoint paths and the random state)
RESUME_ONLY = ("optimizer_states", "lr_schedulers", "loops", "callbacks")


def archived_stage1(path: Path) -> bytes:
    """The bytes the archive keeps of the stage-I checkpoint at ``path``: every entry but
    `RESUME_ONLY`. Loads with ``weights_only=True``, like the file it came from."""
    import torch  # only where a stage I is archived: the study's engine runs without torch

    from prise.training.checkpoint_file import load_checkpoint

    checkpoint: dict[str, Any] = load_checkpoint(path)
    kept = {key: value for key, value in checkpoint.items() if key not in RESUME_ONLY}
    buffer = io.BytesIO()
    torch.save(kept, buffer)
    return buffer.getvalue()
