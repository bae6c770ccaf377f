"""How long a learned chunk representation (FSQ, residual VQ) trains is chosen on validation chunks
of the pretraining demos: `fit` keeps the weights of the lowest validation L1 and stops once
``fit_patience`` measurements bring no new lowest."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from prise.actions.fsq.representation import FsqRepresentation
from prise.actions.rvq.representation import RvqRepresentation

H, A = 10, 4


def _chunks(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, H)[None, :, None]
    return np.clip(rng.uniform(-0.5, 0.5, (n, 1, A)) + rng.uniform(-0.4, 0.4, (n, 1, A)) * t, -1, 1)


def _fsq(**options: object) -> FsqRepresentation:
    return FsqRepresentation(A, H, latent_dim=8, levels=(5, 5), num_tokens=2, width=32, **options)


def test_fit_keeps_the_weights_of_the_lowest_validation_l1_and_stops_after_patience(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    torch.manual_seed(0)
    fsq = _fsq(fit_steps=1000, fit_val_every=10, fit_patience=3)
    chunks, z = _chunks(300, 0), torch.randn(300, 8)
    scripted = iter([0.5, 0.3, 0.4, 0.35, 0.31, 0.2, 0.9])  # the lowest at the 2nd, then 3 without one
    seen: list[dict[str, torch.Tensor]] = []

    def l1(self: FsqRepresentation, *_: torch.Tensor) -> float:
        seen.append({k: v.clone() for k, v in self.state_dict().items()})
        return next(scripted)

    monkeypatch.setattr(FsqRepresentation, "reconstruction_l1", l1)
    fsq.fit(chunks, z, validation=(_chunks(50, 1), torch.randn(50, 8)))
    record = fsq.fit_record
    assert record is not None and len(seen) == 5  # stopped at step 50, 3 measurements after step 20's
    assert record["curve"] == [[10, 0.5], [20, 0.3], [30, 0.4], [40, 0.35], [50, 0.31]]
    assert record["step_kept"] == 20 and record["steps_trained"] == 50 and record["validation_l1"] == 0.3
    kept = fsq.state_dict()
    assert all(torch.equal(kept[k], seen[1][k]) for k in kept)  # step 20's weights, not step 50's
    assert not all(torch.equal(kept[k], seen[4][k]) for k in kept)


@pytest.mark.parametrize("representation", ["fsq", "rvq"])
def test_the_record_is_what_the_kept_weights_score_on_the_validation_chunks(representation: str) -> None:
    torch.manual_seed(0)
    options = {"fit_steps": 120, "fit_val_every": 20, "fit_patience": 2}
    rep = (
        _fsq(**options)
        if representation == "fsq"
        else RvqRepresentation(A, H, latent_dim=8, codes_per_level=8, code_dim=16, width=64, **options)
    )
    val_chunks, val_z = _chunks(60, 1), torch.randn(60, 8)
    rep.fit(_chunks(300, 0), torch.randn(300, 8), validation=(val_chunks, val_z))
    record = rep.fit_record
    assert record["validation_l1"] == min(l1 for _, l1 in record["curve"])
    assert rep.reconstruction_l1(torch.as_tensor(val_chunks).float(), val_z) == pytest.approx(
        record["validation_l1"], rel=1e-6
    )
    assert record["validation_chunks"] == 60 and record["curve"][0][0] == 20
    # the encode/decode a rollout uses gives the same reconstruction as the measurement
    decoded = rep.decode(rep.encode(val_chunks), val_z).actions
    assert float((decoded - torch.as_tensor(val_chunks).float()).abs().mean()) == pytest.approx(
        record["validation_l1"], rel=1e-5
    )
    again = type(rep)(**rep.state())  # the record travels in the state (a checkpoint, the fit cache)
    assert again.fit_record == record


def test_without_validation_chunks_fit_trains_its_steps_and_records_nothing() -> None:
    fsq = _fsq(fit_steps=15)
    fsq.fit(_chunks(100, 0), torch.randn(100, 8))
    assert fsq.fitted and fsq.fit_record is None
    with pytest.raises(ValueError, match="validation: 3 chunks and 2 latents"):
        _fsq(fit_steps=5).fit(
            _chunks(100, 0), torch.randn(100, 8), validation=(_chunks(3, 1), torch.randn(2, 8))
        )
