"""`SkillTokenizer`: BPE training, save/load, token -> codes, and relabeling vs brute force."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from prise.actions.skill_tokenizer import SkillTokenizer


def _corpus(seed: int = 0, n: int = 300, length: int = 60, num_codes: int = 10) -> list[np.ndarray]:
    """Trajectories built from recurring motifs, as skills would recur across demonstrations."""
    rng = np.random.default_rng(seed)
    motifs = [rng.integers(0, num_codes, size=rng.integers(2, 7)) for _ in range(12)]
    return [np.concatenate([motifs[i] for i in rng.integers(0, 12, size=20)])[:length] for _ in range(n)]


@pytest.fixture(scope="module")
def tokenizer() -> SkillTokenizer:
    return SkillTokenizer.train(_corpus(), num_codes=10, vocab_size=60, min_frequency=5, max_token_length=8)


def brute_greedy(tok: SkillTokenizer, codes: np.ndarray) -> list[int]:
    out = []
    for t in range(len(codes)):
        rest = tuple(int(c) for c in codes[t:])
        best = max(
            (i for i, tc in enumerate(tok.tokens) if rest[: len(tc)] == tc), key=lambda i: len(tok.tokens[i])
        )
        out.append(best)
    return out


def brute_bpe_first(tok: SkillTokenizer, codes: np.ndarray) -> list[int]:
    from tokenizers import Tokenizer

    from prise.actions.skill_tokenizer import codes_to_text, text_to_codes

    bpe = Tokenizer.from_str(tok.bpe_json)
    return [
        tok.token_id(text_to_codes(bpe.encode(codes_to_text(codes[t:])).tokens[0])) for t in range(len(codes))
    ]


def test_vocabulary_starts_with_codes_and_learns_longer_tokens(tokenizer: SkillTokenizer) -> None:
    assert len(tokenizer) == 60 and tokenizer.uses_bpe
    assert tokenizer.tokens[:10] == [(c,) for c in range(10)]
    lengths = tokenizer.token_lengths
    assert lengths[10:].min() >= 2 and lengths.max() <= 8
    assert len(set(tokenizer.tokens)) == len(tokenizer.tokens)


def test_unseen_codes_stay_in_the_vocabulary() -> None:
    tok = SkillTokenizer.train(
        [np.array([0, 1, 0, 1, 0, 1] * 5)] * 10, num_codes=6, vocab_size=10, min_frequency=2
    )
    assert tok.tokens[:6] == [(c,) for c in range(6)]
    assert tok.relabel([5, 4, 3]).tolist() == [5, 4, 3]


def test_merges_never_cross_trajectories() -> None:
    # "0 1" occurs only across the boundary of two trajectories, never inside one.
    corpus = [np.array([2, 2, 2, 0])] * 50 + [np.array([1, 3, 3, 3])] * 50
    tok = SkillTokenizer.train(corpus, num_codes=4, vocab_size=30, min_frequency=2)
    assert not any(tuple(t[i : i + 2]) == (0, 1) for t in tok.tokens for i in range(len(t) - 1))


def test_save_load_round_trip(tokenizer: SkillTokenizer, tmp_path: Path) -> None:
    path = tokenizer.save(tmp_path / "vocab.json")
    loaded = SkillTokenizer.load(path)
    assert loaded.tokens == tokenizer.tokens and loaded.num_codes == 10
    seq = _corpus(seed=5, n=1)[0]
    for mode in ("greedy", "bpe_first"):
        assert loaded.relabel(seq, mode).tolist() == tokenizer.relabel(seq, mode).tolist()
    assert SkillTokenizer.from_dict(tokenizer.to_dict()).tokens == tokenizer.tokens
    (tmp_path / "junk.json").write_text('{"tokens": []}')
    with pytest.raises(ValueError, match="junk.json"):
        SkillTokenizer.load(tmp_path / "junk.json")


def test_token_to_codes(tokenizer: SkillTokenizer) -> None:
    for tid in range(len(tokenizer)):
        codes = tokenizer.token_codes(tid)
        assert tokenizer.token_id(codes) == tid
    table = tokenizer.codes_table()
    tid = int(np.argmax(tokenizer.token_lengths))
    n = tokenizer.token_lengths[tid]
    assert tuple(table[tid, :n]) == tokenizer.token_codes(tid) and (table[tid, n:] == -1).all()


@pytest.mark.parametrize("mode", ["greedy", "bpe_first"])
def test_relabel_matches_brute_force_on_random_sequences(tokenizer: SkillTokenizer, mode: str) -> None:
    rng = np.random.default_rng(1)
    reference = brute_greedy if mode == "greedy" else brute_bpe_first
    seqs = [rng.integers(0, 10, size=rng.integers(1, 40)) for _ in range(30)] + _corpus(seed=9, n=10)
    for seq in seqs:
        assert tokenizer.relabel(seq, mode).tolist() == reference(tokenizer, seq)
    if mode == "greedy":  # the batched path agrees, and never matches across trajectories
        assert [x.tolist() for x in tokenizer.relabel_many(seqs)] == [reference(tokenizer, s) for s in seqs]


def test_modes_can_differ_but_both_start_with_the_step_code(tokenizer: SkillTokenizer) -> None:
    seqs = _corpus(seed=3, n=50)
    greedy = np.concatenate(tokenizer.relabel_many(seqs))
    first = np.concatenate([tokenizer.relabel(s, "bpe_first") for s in seqs])
    codes = np.concatenate(seqs)
    table = tokenizer.codes_table()
    assert (table[greedy, 0] == codes).all() and (table[first, 0] == codes).all()
    assert (tokenizer.token_lengths[greedy] >= tokenizer.token_lengths[first]).all()  # greedy is longest


def test_codes_only_vocabulary() -> None:
    tok = SkillTokenizer.codes_only(10)
    assert len(tok) == 10 and not tok.uses_bpe
    seq = np.array([3, 3, 1, 9])
    assert tok.relabel(seq).tolist() == [3, 3, 1, 9] and tok.relabel(seq, "bpe_first").tolist() == [
        3,
        3,
        1,
        9,
    ]


def test_bad_input_is_named() -> None:
    tok = SkillTokenizer.codes_only(4)
    with pytest.raises(ValueError, match=r"\[0, 4\)"):
        tok.relabel([0, 7])
    with pytest.raises(ValueError, match="relabel mode"):
        tok.relabel([0], "longest")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="vocab_size"):
        SkillTokenizer.train([[0, 1]], num_codes=10, vocab_size=5)


def test_encode_covers_the_sequence(tokenizer: SkillTokenizer) -> None:
    seq = _corpus(seed=4, n=1)[0]
    tokens = tokenizer.encode(seq)
    assert [c for t in tokens for c in tokenizer.token_codes(t)] == seq.tolist()
    assert len(tokens) < len(seq)  # motifs compress
