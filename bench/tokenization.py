"""Stage-II speed on a corpus shaped like MT45 pretraining data (4,500 trajectories x 150 codes).

Prints JSON: ``bpe_train_s`` (HF tokenizers BPE, |V| = 200, C = 10), ``relabel_positions_per_s``
(the default greedy longest-prefix relabeling over the whole corpus) and, for reference,
``relabel_bpe_first_positions_per_s`` (the reference code's rule, on 200 trajectories).
Targets: training under 1 s, relabeling at least 1,000,000 positions/s.

    python bench/tokenization.py   (not tokenize.py: that name would shadow the standard library in bench/)
"""

from __future__ import annotations

import json
import time

import numpy as np

from prise.actions.skill_tokenizer import SkillTokenizer


def corpus(n: int = 4500, length: int = 150, num_codes: int = 10, seed: int = 0) -> list[np.ndarray]:
    """Code sequences made of recurring motifs with some noise, like skills recurring across demos."""
    rng = np.random.default_rng(seed)
    motifs = [rng.integers(0, num_codes, size=rng.integers(2, 9)) for _ in range(60)]
    out = []
    for _ in range(n):
        seq = np.concatenate([motifs[i] for i in rng.integers(0, len(motifs), size=length)])[:length]
        noise = rng.random(length) < 0.05
        seq[noise] = rng.integers(0, num_codes, size=int(noise.sum()))
        out.append(seq)
    return out


def main() -> None:
    seqs = corpus()
    start = time.perf_counter()
    tok = SkillTokenizer.train(seqs, num_codes=10, vocab_size=200, min_frequency=5, max_token_length=20)
    train_s = time.perf_counter() - start
    positions = sum(len(s) for s in seqs)
    start = time.perf_counter()
    tok.relabel_many(seqs)
    greedy_s = time.perf_counter() - start
    sample = seqs[:200]
    start = time.perf_counter()
    for s in sample:
        tok.relabel(s, "bpe_first")
    first_s = time.perf_counter() - start
    print(
        json.dumps(
            {
                "bpe_train_s": round(train_s, 3),
                "relabel_positions_per_s": round(positions / greedy_s),
                "relabel_bpe_first_positions_per_s": round(sum(len(s) for s in sample) / first_s),
                "vocab_size": len(tok),
                "max_token_length": int(tok.token_lengths.max()),
                "corpus": f"{len(seqs)} x {len(seqs[0])} codes",
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
