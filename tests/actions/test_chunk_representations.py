"""The chunk representations (FAST, per-dimension bins) on known signals: what they encode,
that decoding inverts it, how a malformed sequence is repaired and counted, and that the state
rebuilds a fitted one."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.fft import dct

from prise.actions.bins.representation import BinsRepresentation
from prise.actions.fast.representation import FastRepresentation
from prise.actions.registry import UnknownRepresentationError, chunk_representation_class

H, A = 10, 4


def _smooth_chunks(n: int = 200, seed: int = 0) -> np.ndarray:
    """Chunks like a scripted policy's: slow ramps and offsets, in [-1, 1]."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, H)[None, :, None]
    return np.clip(rng.uniform(-0.5, 0.5, (n, 1, A)) + rng.uniform(-0.4, 0.4, (n, 1, A)) * t, -1, 1)


def _cosine(k: int, amplitude: float) -> np.ndarray:
    """One chunk whose every dimension is the k-th DCT-II basis vector times ``amplitude``."""
    t = np.arange(H)
    basis = np.cos(np.pi * (t + 0.5) * k / H) * np.sqrt((1 if k == 0 else 2) / H)
    return (amplitude * basis)[None, :, None].repeat(A, axis=2)


def test_fast_puts_a_cosine_in_its_one_coefficient_and_decodes_it_back() -> None:
    fast = FastRepresentation(A, H, scale=10.0, vocab_size=256)
    fast.fit(np.concatenate([_smooth_chunks(), _cosine(3, 0.9)]))
    q = fast.coefficients(_cosine(3, 0.9)).reshape(H, A)
    assert np.all(q[3] == 9) and not np.delete(q, 3, axis=0).any()  # 0.9 x scale 10, nothing else
    decoded = fast.decode(fast.encode(_cosine(3, 0.9)))
    np.testing.assert_allclose(decoded.actions.numpy()[0], _cosine(3, 0.9)[0], atol=1e-6)
    assert not decoded.malformed.any()


def test_fast_round_trip_is_the_rounding_of_the_dct_and_bpe_compresses() -> None:
    chunks = _smooth_chunks()
    fast = FastRepresentation(A, H, scale=10.0, vocab_size=256)
    fast.fit(chunks)
    decoded = fast.decode(fast.encode(chunks)).actions.numpy()
    # exact up to the rounding of each coefficient: |error| of a coefficient <= 0.5 / scale
    err = dct(decoded - chunks, type=2, axis=1, norm="ortho")
    assert np.abs(err).max() <= 0.5 / 10.0 + 1e-9
    # 40 coefficients per chunk; BPE merges the runs of zero high frequencies into few tokens
    assert sum(len(t) for t in fast.encode(chunks)) / (len(chunks) * H) < 1.0
    again = FastRepresentation(**fast.state())  # a checkpoint's rebuild, no refit
    assert again.encode(chunks[:20]) == fast.encode(chunks[:20])


def test_fast_repairs_a_short_or_invalid_sequence_and_counts_it() -> None:
    chunks = _smooth_chunks()
    fast = FastRepresentation(A, H, scale=10.0, vocab_size=256)
    fast.fit(chunks)
    tokens = fast.encode(chunks[:1])[0]
    low = fast.coefficients(chunks[:1]).reshape(H, A)
    short = []  # the tokens of the first 2 frequencies only
    held = 0
    for t in tokens:
        held += len(fast.tokenizer.token_codes(t))
        if held > 2 * A:
            break
        short.append(t)
    decoded = fast.decode([short, tokens, [*tokens, fast.vocab_size + 5]])
    assert decoded.malformed.tolist() == [True, False, True]
    kept = len([c for t in short for c in fast.tokenizer.token_codes(t)])
    want = low.reshape(-1).astype(float)
    want[kept:] = 0  # the missing high frequencies are 0: a low-pass chunk
    got = dct(decoded.actions.numpy()[0].astype(np.float64), type=2, axis=0, norm="ortho") * 10.0
    np.testing.assert_allclose(got.reshape(-1), want, atol=1e-3)


def test_fast_refuses_a_vocabulary_smaller_than_its_coefficients_range() -> None:
    with pytest.raises(ValueError, match="span .* values \\(scale 100.0\\).*raise vocab_size or lower scale"):
        FastRepresentation(A, H, scale=100.0, vocab_size=16).fit(_smooth_chunks())


def test_bins_decode_their_centres_exactly_and_clip_outside_the_percentiles() -> None:
    bins = BinsRepresentation(A, horizon=2, bins=8)
    bins.fit(_smooth_chunks().reshape(-1, 2, A))
    centres = bins.centres()
    idx = np.array([[0, 3, 7, 5], [1, 1, 6, 2]])
    chunk = centres[idx, np.arange(A)][None]  # (1, 2, A) of bin centres
    (tokens,) = bins.encode(chunk)
    assert tokens == idx.reshape(-1).tolist()  # step by step, dimension by dimension
    decoded = bins.decode([tokens])
    np.testing.assert_allclose(decoded.actions.numpy()[0], chunk[0], rtol=1e-6)
    far = np.stack([bins.low - 5, bins.high + 5])[None]  # beyond the 1st / 99th percentiles
    assert bins.encode(far)[0] == [0] * A + [7] * A
    assert BinsRepresentation(**bins.state()).encode(chunk) == [tokens]


def test_bins_hold_the_last_whole_step_of_a_short_sequence() -> None:
    bins = BinsRepresentation(A, horizon=3, bins=8)
    bins.fit(_smooth_chunks().reshape(-1, 2, A)[:, :1].repeat(3, axis=1))
    decoded = bins.decode([[1, 2, 3, 4, 5, 6], [9, 9, 9, 9]])
    assert decoded.malformed.tolist() == [True, True]
    steps = decoded.actions.numpy()
    np.testing.assert_array_equal(steps[0, 1], steps[0, 0]) and np.testing.assert_array_equal(
        steps[0, 2], steps[0, 0]
    )
    np.testing.assert_allclose(steps[0, 0], bins.centres()[[1, 2, 3, 4], np.arange(A)], rtol=1e-6)
    np.testing.assert_allclose(steps[1, 0], bins.centres()[4, :], rtol=1e-6)  # no whole step: middle bins


def test_the_registry_finds_chunk_representations_by_name_only() -> None:
    assert chunk_representation_class("fast") is FastRepresentation
    assert (
        chunk_representation_class("prise.actions.bins.representation.BinsRepresentation")
        is BinsRepresentation
    )
    with pytest.raises(UnknownRepresentationError, match="'prise'.*\\['bins', 'fast', 'fsq', 'rvq'\\]"):
        chunk_representation_class("prise")


def test_fsq_learns_chunks_on_the_state_and_rebuilds_from_its_state_and_weights() -> None:
    from prise.actions.fsq.representation import FsqRepresentation

    torch.manual_seed(0)
    chunks = _smooth_chunks(400)
    z = torch.randn(len(chunks), 8)
    fsq = FsqRepresentation(A, H, latent_dim=8, levels=(5, 5), num_tokens=2, width=32, fit_steps=200)
    untrained = (
        (fsq.reconstruct(torch.as_tensor(chunks).float(), z)[0] - torch.as_tensor(chunks)).abs().mean()
    )
    fsq.fit(chunks, z)
    tokens = fsq.encode(chunks)
    assert all(len(t) == 2 and all(0 <= c < 25 for c in t) for t in tokens)
    decoded = fsq.decode(tokens, z)
    err = (decoded.actions - torch.as_tensor(chunks).float()).abs().mean()
    assert err < 0.5 * untrained and not decoded.malformed.any()  # it learned the chunks
    again = FsqRepresentation(**fsq.state())
    again.load_state_dict(fsq.state_dict())
    assert again.fitted and again.encode(chunks[:30]) == tokens[:30]
    bad = fsq.decode([tokens[0][:1], [*tokens[0], 3], [99, 0]], z[:3])
    assert bad.malformed.tolist() == [True, True, True]
    with pytest.raises(ValueError, match="fsq is decoded on the state"):
        fsq.decode(tokens[:1])


def test_rvq_codes_a_chunk_residually_with_fixed_codebooks() -> None:
    from prise.actions.rvq.representation import RvqRepresentation

    rvq = RvqRepresentation(2, horizon=2, latent_dim=3, levels=2, codes_per_level=3, code_dim=4, fitted=True)
    rvq.encoder = torch.nn.Identity()  # the flattened chunk is its own encoding (H x A = 4 = code_dim)
    big, small = torch.tensor([4.0, 0, 0, 0]), torch.tensor([0, 0.5, 0, 0])
    with torch.no_grad():
        rvq.quantizers[0].codebook.weight.copy_(torch.stack([torch.zeros(4), big, -big]))
        rvq.quantizers[1].codebook.weight.copy_(torch.stack([torch.zeros(4), small, -small]))
    chunks = torch.stack([big + small, big, -big - small, small]).view(4, 2, 2).numpy()
    # level 0 takes the big part; level 1 what is left; level 1's ids are offset by 3
    assert rvq.encode(chunks) == [[1, 4], [1, 3], [2, 5], [0, 4]]
    z = torch.zeros(4, 3)
    ok = rvq.decode([[1, 4], [1, 3], [2, 5], [0, 4]], z)
    bad = rvq.decode([[1, 4], [4, 1], [2], [0, 4, 4]], z)
    assert not ok.malformed.any() and bad.malformed.tolist() == [False, True, True, True]
    assert torch.equal(bad.actions[0], ok.actions[0])  # the same tokens decode the same


def test_rvq_learns_chunks_and_rebuilds_from_its_state_and_weights() -> None:
    from prise.actions.rvq.representation import RvqRepresentation

    torch.manual_seed(0)
    chunks = _smooth_chunks(400)
    z = torch.randn(len(chunks), 8)
    rvq = RvqRepresentation(A, H, latent_dim=8, codes_per_level=8, code_dim=16, width=64, fit_steps=200)
    target = torch.as_tensor(chunks).float()
    before = (rvq._actions(rvq.quantize(target)[0], z)[1] - target).abs().mean()
    rvq.fit(chunks, z)
    tokens = rvq.encode(chunks)
    assert all(0 <= a < 8 <= b < 16 for a, b in tokens)
    err = (rvq.decode(tokens, z).actions - target).abs().mean()
    assert err < 0.5 * before
    again = RvqRepresentation(**rvq.state())
    again.load_state_dict(rvq.state_dict())
    assert again.fitted and again.encode(chunks[:30]) == tokens[:30]
