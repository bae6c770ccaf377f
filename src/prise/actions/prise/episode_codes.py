"""Whole demonstrations -> one code per step, the loop stage II (BPE corpus) and stage III
(relabeling) share. Episodes are unaugmented and each step sees its start-padded T-step history,
as in training."""

from __future__ import annotations

import sys
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
import torch
from rich.progress import track

from prise.actions.prise.network import PriseModel


@torch.no_grad()
def encode_episodes(
    model: PriseModel,
    episodes: Sequence[dict[str, Any]],
    device: torch.device,
    description: str,
    latents: bool = False,
) -> Iterator[tuple[dict[str, Any], np.ndarray, np.ndarray | None]]:
    """``(episode, codes (L,), z (L, D) or None)`` for every episode in order, with the model in
    eval mode (restored after). ``episodes`` is a `DemoEpisodeDataset` (or any sequence of its
    items); ``latents`` also returns each step's ``z_t``."""
    was_training = model.training
    model.eval()
    try:
        for i in track(range(len(episodes)), description=description, disable=not sys.stderr.isatty()):
            ep = episodes[i]
            obs = {k: v.to(device) for k, v in ep["obs"].items()}
            emb = ep["task_emb"].to(device) if ep.get("task_emb") is not None else None
            z = model.episode_latents(obs, emb)
            codes = model.quantizer.codes_of(model.action_encoder(z, ep["actions"].to(device)))
            yield ep, codes.cpu().numpy(), (z.float().cpu().numpy() if latents else None)
    finally:
        model.train(was_training)
