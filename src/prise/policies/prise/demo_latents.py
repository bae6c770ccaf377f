"""Stage III's per-step tables of its demonstrations: target tokens, and (optionally) cached latents.

Every demo step gets its target skill token (relabeling, computed once per run). With a frozen
encoder and unaugmented inputs ``z_t`` is the same every epoch, so the latents can be computed
in the same pass and training then gathers windows ``z_t .. z_{t+K}`` from the table instead of
re-encoding observation windows (`DemoLatents.window`): same values, a fraction of the work.

The pass runs on the training device. Under DDP each rank encodes a share of the episodes and the
shares are exchanged, so the demos are encoded once per run, not once per rank.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import Subset

from prise.actions.episode_codes import StepCoder, encode_episodes
from prise.actions.skill_tokenizer import RelabelMode, SkillTokenizer
from prise.nn.state_encoder import StateEncoder

EpisodeTable = tuple[int, int, np.ndarray, np.ndarray | None, np.ndarray]  # task, ep, codes, z, actions


def _encode_share(
    encoder: StateEncoder,
    coder: StepCoder,
    episodes: Any,
    device: torch.device,
    keep_latents: bool,
    rank: int,
    world: int,
) -> list[EpisodeTable]:
    share = Subset(episodes, range(rank, len(episodes), world))  # read one episode at a time
    out = []
    for ep, codes, z in encode_episodes(
        encoder, coder, share, device, "encoding demos", latents=keep_latents
    ):
        actions = ep["actions"].numpy() if keep_latents else np.zeros((0, 0), np.float32)
        out.append((int(ep["task_id"]), int(ep["episode"]), codes, z, actions))
    return out


@dataclass
class DemoLatents:
    """Flat per-step tables over every demo step (train and val episodes).

    Attributes:
        targets: ``(N,)`` target token of each step.
        offsets: ``(tasks, episodes)`` flat index of each episode's first step (-1: not loaded).
        ends: ``(N,)`` flat index one past the last step of each step's episode.
        z: ``(N, D)`` cached latents, or ``None`` when not cached.
        actions: ``(N, A)`` actions (with ``z``), or ``None``.
    """

    targets: torch.Tensor
    offsets: torch.Tensor
    ends: torch.Tensor
    z: torch.Tensor | None = None
    actions: torch.Tensor | None = None

    @staticmethod
    @torch.no_grad()
    def build(
        encoder: StateEncoder,
        coder: StepCoder,
        splits: Sequence[Any],
        num_tasks: int,
        max_episodes: int,
        tokenizer: SkillTokenizer,
        relabel: RelabelMode,
        device: torch.device,
        keep_latents: bool,
        rank: int = 0,
        world: int = 1,
    ) -> DemoLatents:
        """Encode every episode of ``splits`` (`DemoEpisodeDataset` s) once, relabel, and gather.

        Args:
            encoder: the frozen state encoder G, on ``device``.
            coder: what gives each step its code (the policy's representation), on ``device``.
            splits: the episode datasets (e.g. train and val).
            num_tasks: tasks of the datamodule (rows of ``offsets``).
            max_episodes: the most episodes of a task (columns of ``offsets``).
            tokenizer: the skill vocabulary.
            relabel: the relabeling rule.
            device: where to encode and where the tables live.
            keep_latents: also keep ``z`` and the actions (cached-latent training).
            rank: this process's rank; ``world``: the number of processes sharing the work.
            world: processes sharing the work (DDP); each encodes every ``world``-th episode.
        """
        tables: list[EpisodeTable] = []
        for episodes in splits:
            mine = _encode_share(encoder, coder, episodes, device, keep_latents, rank, world)
            if world > 1 and dist.is_available() and dist.is_initialized():
                shares: list[Any] = [None] * world
                dist.all_gather_object(shares, mine)
                mine = [row for share in shares for row in share]
            tables += mine
        tables.sort(key=lambda row: (row[0], row[1]))  # one order on every rank
        labels = tokenizer.relabel_many([row[2] for row in tables], relabel)
        offsets = torch.full((num_tasks, max_episodes), -1, dtype=torch.long)
        ends, start = [], 0
        for (task, ep, *_), chunk in zip(tables, labels, strict=True):
            offsets[task, ep] = start
            start += len(chunk)
            ends.append(np.full(len(chunk), start, dtype=np.int64))
        out = DemoLatents(
            targets=torch.as_tensor(np.concatenate(labels), dtype=torch.long, device=device),
            offsets=offsets.to(device),
            ends=torch.as_tensor(np.concatenate(ends), device=device),
        )
        if keep_latents:
            out.z = torch.as_tensor(np.concatenate([row[3] for row in tables]), device=device)
            out.actions = torch.as_tensor(np.concatenate([row[4] for row in tables]), device=device)
        return out

    def to(self, device: torch.device) -> DemoLatents:
        move = lambda t: None if t is None else t.to(device)  # noqa: E731
        return DemoLatents(
            move(self.targets), move(self.offsets), move(self.ends), move(self.z), move(self.actions)
        )

    def flat(self, batch: dict[str, Any]) -> torch.Tensor:
        """Flat step index of each ``(task_id, episode, step)`` of a batch."""
        return self.offsets[batch["task_id"], batch["episode"]] + batch["step"]

    def window(self, flat: torch.Tensor, future: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``z (B, K+1, D)``, ``actions (B, K+1, A)`` and ``valid (B, K+1)`` of windows at ``flat``,
        as the window loader pads them (steps past the episode end repeat the last, not valid)."""
        assert self.z is not None and self.actions is not None, "latents were not cached"
        steps = flat[:, None] + torch.arange(future + 1, device=flat.device)[None]
        end = self.ends[flat][:, None]
        valid = steps < end
        steps = torch.minimum(steps, end - 1)
        return self.z[steps], self.actions[steps], valid
