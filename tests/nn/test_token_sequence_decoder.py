"""The autoregressive token decoder: its teacher-forced loss is the sum of each token's loss
given the tokens before it (the causal mask lets no position see ahead), and generation stops
at end-of-sequence or the cap."""

from __future__ import annotations

import pytest
import torch

from prise.nn.token_sequence_decoder import TokenSequenceDecoder


def test_teacher_forced_loss_is_the_sum_of_the_per_token_losses() -> None:
    torch.manual_seed(0)
    decoder = TokenSequenceDecoder(
        latent_dim=8, vocab_size=11, max_tokens=6, width=16, depth=2, heads=2
    ).eval()
    z = torch.randn(3, 8)
    tokens = torch.tensor([[3, 1, 4, 1, 5], [9, 2, 6, 0, 0], [5, 3, 5, 8, 9]])
    lengths = torch.tensor([5, 3, 4])
    want = []
    for i in range(3):
        total = 0.0
        seq = tokens[i, : lengths[i]].tolist() + [decoder.eos]
        for j, target in enumerate(seq):  # one prefix at a time: z, then the tokens before j
            logits = decoder(z[i : i + 1], tokens[i : i + 1, :j])[0, -1]
            total -= float(torch.log_softmax(logits.detach(), -1)[target])
        want.append(total)
    assert torch.allclose(decoder.loss(z, tokens, lengths), torch.tensor(want).mean(), atol=1e-5)
    # what lies past a row's end cannot change its loss
    noisy = tokens.clone()
    noisy[1, 3:] = torch.tensor([7, 7])
    assert torch.allclose(decoder.loss(z, noisy, lengths), decoder.loss(z, tokens, lengths), atol=1e-6)


def test_generation_stops_at_the_end_token_or_the_cap() -> None:
    torch.manual_seed(0)
    decoder = TokenSequenceDecoder(latent_dim=4, vocab_size=5, max_tokens=7, width=8, depth=1, heads=2).eval()
    with torch.no_grad():
        decoder.out.bias.zero_()
        decoder.out.bias[2] = 100.0  # always token 2: never ends, so the cap stops it
    assert decoder.generate(torch.randn(2, 4)) == [[2] * 7, [2] * 7]
    assert decoder.generate(torch.randn(1, 4), max_tokens=3) == [[2] * 3]
    with torch.no_grad():
        decoder.out.bias[decoder.eos] = 200.0  # the end token first
    assert decoder.generate(torch.randn(2, 4)) == [[], []]


def test_length_buckets_give_the_same_loss_and_gradient_as_one_padded_batch() -> None:
    torch.manual_seed(0)
    lengths = torch.tensor([1, 9, 4, 4, 12, 2, 7, 3, 12, 5, 6, 1, 10])  # FAST-like: mostly short
    z, tokens = torch.randn(13, 8), torch.randint(0, 11, (13, 12))
    weights = TokenSequenceDecoder(8, 11, 12, width=16, depth=2, heads=2).state_dict()
    results = []
    for buckets in (1, 3, 4, 13, 20):  # 20 > rows: some groups are empty
        decoder = TokenSequenceDecoder(8, 11, 12, width=16, depth=2, heads=2, length_buckets=buckets)
        decoder.load_state_dict(weights)
        loss = decoder.loss(z, tokens, lengths)
        loss.backward()
        results.append((loss.detach(), [p.grad.clone() for p in decoder.parameters()]))
    (want, want_grads), *others = results
    for loss, grads in others:
        assert torch.allclose(loss, want, atol=1e-5)
        assert all(torch.allclose(g, w, atol=1e-5) for g, w in zip(grads, want_grads, strict=True))
    # the padded batch projected every position of every row; now only each row's own count
    decoder = TokenSequenceDecoder(8, 11, 12, width=16, depth=2, heads=2, length_buckets=4)
    projected: list[int] = []
    decoder.out.register_forward_hook(lambda m, inp, out: projected.append(inp[0].shape[0]))
    decoder.loss(z, tokens, lengths)
    assert sum(projected) == int(lengths.sum()) + 13  # every token and every row's end, nothing else
    with pytest.raises(ValueError, match="length_buckets=0"):
        TokenSequenceDecoder(8, 11, 12, length_buckets=0)


@pytest.mark.parametrize("depth", [1, 3])
def test_cached_generation_gives_the_full_passes_sequences(depth: int) -> None:
    torch.manual_seed(1)
    decoder = TokenSequenceDecoder(8, 6, 9, width=16, depth=depth, heads=4).eval()
    with torch.no_grad():
        decoder.out.bias[decoder.eos] = -0.5  # some rows end early, some run to the cap
    z = 3 * torch.randn(24, 8)
    got = decoder.generate(z)
    assert got == decoder.generate(z, use_cache=False)
    assert {0, 9} < {len(seq) for seq in got}  # rows end at once, in between and at the cap
    with torch.no_grad():  # the cached step's logits are the full pass's at every position
        tokens = torch.tensor([seq + [0] * (9 - len(seq)) for seq in got])
        cache: list[tuple[torch.Tensor, torch.Tensor]] = []
        x = decoder.prefix(z)[:, None] + decoder.position[:1]
        full = decoder(z, tokens)
        for step in range(10):
            cached = decoder.out(decoder.norm(decoder._cached_step(x, cache)))[:, -1]
            assert torch.allclose(cached, full[:, step], atol=1e-5)
            if step < 9:
                x = decoder.embed(tokens[:, step : step + 1]) + decoder.position[step + 1 : step + 2]
    # sampling draws one token per step in the same order, so one seed gives one set of rows
    torch.manual_seed(7)
    sampled = decoder.generate(z, sample=True)
    torch.manual_seed(7)
    assert sampled == decoder.generate(z, sample=True, use_cache=False)
