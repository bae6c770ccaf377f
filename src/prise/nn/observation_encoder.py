"""Per-modality encoders, chosen per observation key, turning an observation dict into tokens."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Literal

import torch
from torch import nn

from prise.nn.drq_encoder import DrQEncoder
from prise.nn.mlp import MLP
from prise.nn.resnet_film import ResNetFiLMEncoder

EncoderKind = Literal["drq", "resnet_film", "mlp", "linear"]
TASK_KEY = "task_emb"


def default_encoder(shape: Sequence[int]) -> EncoderKind:
    """Images of up to 100 px -> DrQ CNN, larger images -> ResNet-T with FiLM, vectors -> MLP."""
    if len(shape) == 3:
        return "drq" if shape[0] <= 100 else "resnet_film"
    return "mlp"


class LowDimEncoder(nn.Module):
    """An MLP with LayerNorm for low-dim vectors (state, proprio).

    Args:
        in_dim: flattened width of one step.
        out_dim: token width.
    """

    def __init__(self, in_dim: int, out_dim: int) -> None:
        super().__init__()
        self.net = nn.Sequential(MLP(in_dim, out_dim, out_dim, 2), nn.LayerNorm(out_dim))

    def forward(self, x: torch.Tensor, task_emb: torch.Tensor | None = None) -> torch.Tensor:
        return self.net(x.float().reshape(x.shape[0], -1))


class LinearEncoder(nn.Module):
    """One Linear layer for low-dim vectors: the paper's proprio encoder (Zheng et al., 2024, App. B).

    Args:
        in_dim: flattened width of one step.
        out_dim: token width.
    """

    def __init__(self, in_dim: int, out_dim: int) -> None:
        super().__init__()
        self.net = nn.Linear(in_dim, out_dim)

    def forward(self, x: torch.Tensor, task_emb: torch.Tensor | None = None) -> torch.Tensor:
        return self.net(x.float().reshape(x.shape[0], -1))


class ObservationEncoder(nn.Module):
    """Encodes each observation key with its own encoder, plus a projection of ``task_emb``.

    Output: one ``embed_dim`` token per modality per step, ``(B, L, M, D)``, in the order of
    ``self.keys`` (the task token last).

    Args:
        obs_shapes: per-step shape of every observation key the model uses.
        task_emb_dim: width of ``task_emb`` (0: no task token).
        embed_dim: token width ``D``.
        encoders: key -> ``drq``, ``resnet_film``, ``mlp`` or ``linear``; keys left out get a
            default by shape.
    """

    def __init__(
        self,
        obs_shapes: Mapping[str, Sequence[int]],
        task_emb_dim: int,
        embed_dim: int = 256,
        encoders: Mapping[str, EncoderKind] | None = None,
    ) -> None:
        super().__init__()
        encoders = dict(encoders or {})
        unknown = set(encoders) - set(obs_shapes)
        if unknown:
            raise ValueError(
                f"encoders name keys the data does not have: {sorted(unknown)}; "
                f"data keys: {sorted(obs_shapes)}"
            )
        self.keys = list(obs_shapes)
        self.encoders = nn.ModuleDict()
        self.kinds: dict[str, EncoderKind] = {}
        for key, shape in obs_shapes.items():
            kind = encoders.get(key, default_encoder(shape))
            self.kinds[key] = kind
            if kind == "drq":
                self.encoders[key] = DrQEncoder(tuple(shape), embed_dim)  # type: ignore[arg-type]
            elif kind == "resnet_film":
                image_shape: tuple[int, int, int] = tuple(shape)  # type: ignore[assignment]
                self.encoders[key] = ResNetFiLMEncoder(image_shape, task_emb_dim, embed_dim)
            elif kind == "mlp":
                self.encoders[key] = LowDimEncoder(int(torch.Size(shape).numel()), embed_dim)
            elif kind == "linear":
                self.encoders[key] = LinearEncoder(int(torch.Size(shape).numel()), embed_dim)
            else:
                raise ValueError(
                    f"unknown encoder {kind!r} for key {key!r}; expected drq, resnet_film, mlp or linear"
                )
        self.task_proj = nn.Linear(task_emb_dim, embed_dim) if task_emb_dim else None
        self.embed_dim = embed_dim

    @property
    def num_modalities(self) -> int:
        return len(self.keys) + (self.task_proj is not None)

    def forward(self, obs: Mapping[str, torch.Tensor], task_emb: torch.Tensor | None = None) -> torch.Tensor:
        """``obs[key]``: ``(B, L, ...)``; ``task_emb``: ``(B, E)``. Returns ``(B, L, M, D)``.

        Every frame goes through its encoder once, as one batch of ``B * L``.
        """
        b, length = next(iter(obs.values())).shape[:2]
        flat_task = None
        if task_emb is not None:
            flat_task = task_emb[:, None].expand(b, length, task_emb.shape[-1]).reshape(b * length, -1)
        tokens = []
        for key in self.keys:
            x = obs[key].reshape(b * length, *obs[key].shape[2:])
            tokens.append(self.encoders[key](x, flat_task).reshape(b, length, -1))
        if self.task_proj is not None:
            if task_emb is None:
                raise ValueError("this encoder was built with a task token: pass task_emb")
            tokens.append(self.task_proj(task_emb)[:, None].expand(b, length, self.embed_dim))
        return torch.stack(tokens, dim=2)
