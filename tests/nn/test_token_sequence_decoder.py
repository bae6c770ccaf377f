"""The autoregressive token decoder: its teacher-forced loss is the sum of each token's loss
given the tokens before it (the causal mask lets no position see ahead), and generation stops
at end-of-sequence or the cap."""

from __future__ import annotations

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
