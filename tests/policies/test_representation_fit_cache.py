"""`RepresentationFitCache`: the runs of one seed fit a chunk representation once, a hit is what
the fit would have given (weights, tokens, and the RNG the rest of the run draws from), and
anything the fit reads that differs (here: the seed's initial weights and RNG) misses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from prise.nn.state_encoder import StateEncoder
from prise.policies.chunk_tokens.fit_cache import CACHE_FOLDER, LatentInputsDigest
from prise.policies.chunk_tokens.policy import ChunkTokenPolicy
from tests.builders import chunk_token_policy, stage1_checkpoint

H = 4
OPTIONS = {"rvq": {"fit_steps": 30}, "fast": {"vocab_size": 256}}


@pytest.mark.parametrize("representation", ["rvq", "fast"])
def test_the_same_fit_is_taken_from_the_cache(
    representation: str, stage1_run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PRISE_CACHE_DIR", str(tmp_path / "cache"))
    entries = tmp_path / "cache" / CACHE_FOLDER

    def build(seed: int, **more: object) -> tuple[ChunkTokenPolicy, torch.Tensor]:
        torch.manual_seed(seed)
        policy = chunk_token_policy(stage1_run, representation, H, OPTIONS[representation], **more)
        return policy, torch.get_rng_state()

    first, rng_first = build(0)
    assert not first.fit_cached and first.fit_seconds is not None and len(list(entries.glob("*.pt"))) == 1
    cls, fits = type(first.actions), []
    original = cls.fit
    monkeypatch.setattr(cls, "fit", lambda self, *a, **k: (fits.append(1), original(self, *a, **k))[1])

    encoded = []  # a hit encodes no latents: its key is what they are computed from
    latents = StateEncoder.episode_latents
    monkeypatch.setattr(
        StateEncoder, "episode_latents", lambda self, *a, **k: (encoded.append(1), latents(self, *a, **k))[1]
    )
    second, rng_second = build(0)
    assert fits == [] and encoded == [] and second.fit_cached and second.fit_seconds == first.fit_seconds
    assert torch.equal(rng_second, rng_first)  # the decoder after the fit starts from the same draws
    for (name, a), (_, b) in zip(first.state_dict().items(), second.state_dict().items(), strict=True):
        assert torch.equal(a, b), name
    chunks = np.random.default_rng(0).uniform(-1, 1, (6, H, 4))
    assert second.actions.encode(chunks) == first.actions.encode(chunks)

    build(1)  # another seed: other initial weights and RNG, so another fit
    assert fits == [1] and len(list(entries.glob("*.pt"))) == 2
    build(0, fit_cache=False)
    assert fits == [1, 1] and len(list(entries.glob("*.pt"))) == 2  # fitted, nothing stored


def test_a_broken_entry_is_fitted_again_and_replaced(
    stage1_run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("PRISE_CACHE_DIR", str(tmp_path / "cache"))

    def build() -> ChunkTokenPolicy:
        torch.manual_seed(0)
        return ChunkTokenPolicy(
            stage1_checkpoint(stage1_run),
            representation="bins",
            horizon=H,
            representation_options={"bins": 16},
        )

    first = build()
    (entry,) = (tmp_path / "cache" / CACHE_FOLDER).glob("*.pt")
    entry.write_bytes(b"half a file")
    again = build()
    assert not again.fit_cached and "a cached representation fit cannot be read" in capsys.readouterr().err
    assert np.array_equal(again.actions.low, first.actions.low)
    assert build().fit_cached  # the refit replaced it


def test_the_latents_key_changes_with_the_encoder_and_every_input() -> None:
    """What a state-conditioned fit's latents come from, hashed: the same inputs give the same
    key, and another weight, observation or task embedding another one."""
    torch.manual_seed(0)
    encoder = torch.nn.Sequential(torch.nn.Linear(3, 2))
    episodes = [{"obs": {"state": torch.randn(5, 3)}, "task_emb": torch.randn(4)} for _ in range(2)]

    def key(enc: torch.nn.Module, eps: list[dict]) -> str:
        digest = LatentInputsDigest(enc)
        for ep in eps:
            digest.add(ep)
        return digest.hexdigest()

    base = key(encoder, episodes)
    assert key(encoder, [{**ep} for ep in episodes]) == base
    other = torch.nn.Sequential(torch.nn.Linear(3, 2))
    obs = [{**episodes[0], "obs": {"state": episodes[0]["obs"]["state"] + 1e-6}}, episodes[1]]
    emb = [episodes[0], {**episodes[1], "task_emb": torch.zeros(4)}]
    assert (
        len({base, key(other, episodes), key(encoder, obs), key(encoder, emb), key(encoder, episodes[:1])})
        == 5
    )
