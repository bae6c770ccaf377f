"""`ChunkStepTables`: every demo step's ``z_t`` and target tokens, computed once per run.

The token policy's encoder and representation are frozen, and state inputs are not augmented, so
each training window's latent ``z_t`` and the tokens of its chunk ``a_t .. a_{t+H-1}`` are the same
every epoch. Computing them once (the few-shot demos: a few thousand steps) and gathering them by
step index turns a training step into the token decoder's work alone: same values, as PRISE's
cached latents (`prise.policies.prise.demo_latents`) do for stage III. Steps past an episode's end
hold its last action, as `episode_chunks` and the window loader pad them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from prise.actions.chunk_representation import ChunkRepresentation
from prise.nn.state_encoder import StateEncoder


def episode_chunks(actions: np.ndarray, horizon: int, stride: int = 1) -> np.ndarray:
    """The ``(n, H, A)`` chunks ``a_t .. a_{t+H-1}`` of one episode's ``(T, A)`` actions, every
    ``stride`` steps; past the end the last action is repeated."""
    a = np.asarray(actions, dtype=np.float64)
    padded = np.concatenate([a, np.repeat(a[-1:], horizon - 1, axis=0)])
    starts = np.arange(0, len(a), stride)
    return padded[starts[:, None] + np.arange(horizon)]


@dataclass
class ChunkStepTables:
    """Flat per-step tables over the demos of every split.

    Attributes:
        offsets: ``(tasks, episodes)`` flat index of each episode's first step (-1: not loaded).
        z: ``(N, D)`` each step's latent ``z_t``.
        tokens: ``(N, L)`` each step's chunk tokens, padded with 0.
        lengths: ``(N,)`` each sequence's length.
        actions: ``(N, A)`` each step's action ``a_t``.
        last: ``(N,)`` flat index of each step's episode's last step.
    """

    offsets: torch.Tensor
    z: torch.Tensor
    tokens: torch.Tensor
    lengths: torch.Tensor
    actions: torch.Tensor
    last: torch.Tensor

    @staticmethod
    @torch.no_grad()
    def build(
        encoder: StateEncoder,
        representation: ChunkRepresentation,
        splits: Sequence[Any],
        num_tasks: int,
        max_episodes: int,
        device: torch.device,
    ) -> ChunkStepTables:
        """Encode every episode of ``splits`` (`DemoEpisodeDataset` s) once.

        Args:
            encoder: the frozen state encoder G, on ``device``.
            representation: the fitted chunk representation.
            splits: the episode datasets (train and val).
            num_tasks: tasks of the datamodule (rows of ``offsets``).
            max_episodes: the most episodes of a task (columns of ``offsets``).
            device: where to encode and where the tables live.
        """
        offsets = torch.full((num_tasks, max_episodes), -1, dtype=torch.long)
        z, sequences, actions, last, start = [], [], [], [], 0
        for episodes in splits:
            for ep in episodes:
                obs = {k: v.to(device) for k, v in ep["obs"].items()}
                emb = ep.get("task_emb")
                z.append(encoder.episode_latents(obs, None if emb is None else emb.to(device)))
                steps = ep["actions"].double().numpy()
                sequences += representation.encode(episode_chunks(steps, representation.horizon))
                actions.append(ep["actions"].float())
                offsets[int(ep["task_id"]), int(ep["episode"])] = start
                start += len(steps)
                last.append(torch.full((len(steps),), start - 1, dtype=torch.long))
        lengths = torch.tensor([len(s) for s in sequences], dtype=torch.long)
        tokens = torch.zeros(len(sequences), int(lengths.max()), dtype=torch.long)
        for i, s in enumerate(sequences):
            tokens[i, : len(s)] = torch.as_tensor(s, dtype=torch.long)
        return ChunkStepTables(
            offsets.to(device),
            torch.cat(z),
            tokens.to(device),
            lengths.to(device),
            torch.cat(actions).to(device),
            torch.cat(last).to(device),
        )

    def flat(self, batch: dict[str, Any]) -> torch.Tensor:
        """Flat step index of each ``(task_id, episode, step)`` of a batch."""
        return self.offsets[batch["task_id"], batch["episode"]] + batch["step"]

    def targets(self, flat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The padded tokens ``(B, L)`` (cut to the batch's longest) and lengths ``(B,)`` at ``flat``."""
        lengths = self.lengths[flat]
        return self.tokens[flat, : int(lengths.max())], lengths

    def chunks(self, flat: torch.Tensor, horizon: int) -> tuple[torch.Tensor, torch.Tensor]:
        """The demo's actions ``a_t .. a_{t+H-1}`` ``(B, H, A)`` at ``flat`` and which of them are
        in the episode ``(B, H)`` (past its end: its last action, not valid), as the windows give."""
        ahead = flat[:, None] + torch.arange(horizon, device=flat.device)
        last = self.last[flat][:, None]
        return self.actions[torch.minimum(ahead, last)], ahead <= last
