"""Whole demonstrations -> one code per step, the loop stage II (BPE corpus) and stage III
(relabeling) share. Episodes are unaugmented and each step sees its start-padded T-step history,
as in training."""

from __future__ import annotations

import sys
from collections.abc import Iterator, Sequence
from typing import Any, Protocol

import numpy as np
import torch
from rich.progress import track

from prise.nn.state_encoder import StateEncoder


class StepCoder(Protocol):
    """Anything that codes steps: an `ActionRepresentation`, or stage I's `PriseModel` itself."""

    training: bool

    def step_codes(self, z: torch.Tensor, actions: torch.Tensor) -> torch.Tensor: ...
    def train(self, mode: bool = True) -> Any: ...


@torch.no_grad()
def encode_episodes(
    encoder: StateEncoder,
    coder: StepCoder,
    episodes: Sequence[dict[str, Any]],
    device: torch.device,
    description: str,
    latents: bool = False,
) -> Iterator[tuple[dict[str, Any], np.ndarray, np.ndarray | None]]:
    """``(episode, codes (L,), z (L, D) or None)`` for every episode in order: ``z`` from the state
    encoder, codes from ``coder``, both in eval mode (restored after). ``episodes`` is a
    `DemoEpisodeDataset` (or any sequence of its items); ``latents`` also returns each step's
    ``z_t``."""
    modes = [(m, m.training) for m in (encoder, coder)]
    for m, _ in modes:
        m.train(False)
    try:
        for i in track(range(len(episodes)), description=description, disable=not sys.stderr.isatty()):
            ep = episodes[i]
            obs = {k: v.to(device) for k, v in ep["obs"].items()}
            emb = ep["task_emb"].to(device) if ep.get("task_emb") is not None else None
            z = encoder.episode_latents(obs, emb)
            codes = coder.step_codes(z, ep["actions"].to(device))
            yield ep, codes.cpu().numpy(), (z.float().cpu().numpy() if latents else None)
    finally:
        for m, mode in modes:
            m.train(mode)
