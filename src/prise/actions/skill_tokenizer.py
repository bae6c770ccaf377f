"""The skill vocabulary: BPE over action-code sequences, token -> codes, and relabeling.

Stage II of PRISE (Zheng et al., 2024, Sec. 4.2): every pretraining trajectory is encoded into
one code per step; each trajectory is one "word", so merges never cross trajectories; BPE
(HuggingFace ``tokenizers``) grows a vocabulary of skill tokens, each a sequence of codes.

Relabeling gives every step ``t`` a target token for the policy:

- ``"greedy"`` (the paper's rule, default): the longest vocabulary token that is a prefix of
  ``codes[t:]``;
- ``"bpe_first"`` (what the reference code did): the first token of the BPE encoding of
  ``codes[t:]``, i.e. merges applied in rank order. The two differ on some steps.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

from prise.core.atomic_write import write_text_atomic

RelabelMode = Literal["greedy", "bpe_first"]
# Codes become CJK characters so that each code is exactly one character for the BPE model.
_CODE_BASE = 0x4E00
FORMAT_VERSION = 1


def codes_to_text(codes: Iterable[int]) -> str:
    return "".join(chr(_CODE_BASE + int(c)) for c in codes)


def text_to_codes(text: str) -> tuple[int, ...]:
    return tuple(ord(ch) - _CODE_BASE for ch in text)


class SkillTokenizer:
    """A vocabulary of skill tokens over ``num_codes`` action codes.

    Token ids ``0 .. num_codes-1`` are the single codes (so every position can be labelled);
    longer tokens follow in the order BPE learned them.

    Args:
        num_codes: ``C``, the codebook size of the stage-I quantizer.
        tokens: the code sequence of every token, indexed by token id; the first ``num_codes``
            must be the single codes ``(0,) .. (C-1,)``.
        bpe_json: the serialized HuggingFace tokenizer (needed for ``"bpe_first"`` relabeling);
            ``None`` for the no-BPE vocabulary.
    """

    def __init__(self, num_codes: int, tokens: Sequence[Sequence[int]], bpe_json: str | None = None) -> None:
        self.num_codes = int(num_codes)
        self.tokens: list[tuple[int, ...]] = [tuple(int(c) for c in t) for t in tokens]
        if self.tokens[: self.num_codes] != [(c,) for c in range(self.num_codes)]:
            raise ValueError("the first num_codes tokens must be the single codes (0,) .. (C-1,)")
        if any(not t or min(t) < 0 or max(t) >= self.num_codes for t in self.tokens):
            raise ValueError(f"every token must be a non-empty sequence of codes in [0, {self.num_codes})")
        self.bpe_json = bpe_json
        self._bpe: Any = None
        self._index = {t: i for i, t in enumerate(self.tokens)}
        self._build_trie()

    # --- construction -------------------------------------------------------------------
    @classmethod
    def train(
        cls,
        sequences: Iterable[Sequence[int]],
        num_codes: int,
        vocab_size: int = 200,
        min_frequency: int = 5,
        max_token_length: int = 20,
    ) -> SkillTokenizer:
        """Learn a BPE vocabulary of (at most) ``vocab_size`` tokens from code sequences.

        Args:
            sequences: one code sequence per trajectory (merges never cross trajectories).
            num_codes: ``C``; all codes are in the vocabulary even if unseen.
            vocab_size: ``|V|``, including the ``C`` single codes (paper: 200).
            min_frequency: a pair must occur this often to be merged (reference: 5).
            max_token_length: longest token, in codes (reference: 20).
        """
        from tokenizers import Tokenizer, models, trainers

        if vocab_size < num_codes:
            raise ValueError(f"vocab_size ({vocab_size}) must be >= num_codes ({num_codes})")
        alphabet = [chr(_CODE_BASE + c) for c in range(num_codes)]
        bpe = Tokenizer(models.BPE())
        trainer = trainers.BpeTrainer(
            vocab_size=vocab_size,
            min_frequency=min_frequency,
            max_token_length=max_token_length,
            initial_alphabet=alphabet,
            limit_alphabet=num_codes,
            show_progress=False,
            special_tokens=[],
        )
        # No pre-tokenizer: each trajectory is one word.
        bpe.train_from_iterator((codes_to_text(s) for s in sequences if len(s)), trainer=trainer)
        learned = sorted(bpe.get_vocab().items(), key=lambda kv: kv[1])
        longer = [text_to_codes(text) for text, _ in learned if len(text) > 1]
        tokens = [(c,) for c in range(num_codes)] + longer
        return cls(num_codes, tokens, bpe.to_str())

    @classmethod
    def codes_only(cls, num_codes: int) -> SkillTokenizer:
        """The "PRISE without BPE" ablation: the vocabulary is the ``C`` codes themselves."""
        return cls(num_codes, [(c,) for c in range(num_codes)], None)

    # --- (de)serialization ----------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "format": "prise-skill-vocabulary",
            "version": FORMAT_VERSION,
            "num_codes": self.num_codes,
            "tokens": [list(t) for t in self.tokens],
            "bpe": self.bpe_json,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SkillTokenizer:
        if data.get("format") != "prise-skill-vocabulary":
            raise ValueError("not a PRISE skill vocabulary (missing format: prise-skill-vocabulary)")
        return cls(int(data["num_codes"]), data["tokens"], data.get("bpe"))

    def save(self, path: str | Path) -> Path:
        """Write the vocabulary as JSON, atomically."""
        return write_text_atomic(path, json.dumps(self.to_dict()))

    @classmethod
    def load(cls, path: str | Path) -> SkillTokenizer:
        try:
            return cls.from_dict(json.loads(Path(path).read_text()))
        except (json.JSONDecodeError, KeyError, ValueError) as err:
            raise ValueError(f"{path}: not a valid skill vocabulary ({err})") from err

    # --- queries ----------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.tokens)

    @property
    def uses_bpe(self) -> bool:
        return self.bpe_json is not None

    def token_codes(self, token: int) -> tuple[int, ...]:
        """The code sequence a token stands for."""
        return self.tokens[token]

    def token_id(self, codes: Sequence[int]) -> int:
        """The id of the token whose codes are exactly ``codes`` (KeyError if none)."""
        return self._index[tuple(int(c) for c in codes)]

    @property
    def token_lengths(self) -> np.ndarray:
        return np.array([len(t) for t in self.tokens], dtype=np.int64)

    def codes_table(self, pad: int = -1) -> np.ndarray:
        """``(V, max_len)`` codes of every token, padded with ``pad``."""
        table = np.full((len(self.tokens), int(self.token_lengths.max())), pad, dtype=np.int64)
        for i, t in enumerate(self.tokens):
            table[i, : len(t)] = t
        return table

    # --- relabeling -------------------------------------------------------------------------
    def _build_trie(self) -> None:
        """A trie as arrays (child[node, code], token_at[node]) for vectorized longest-prefix match."""
        child = [[-1] * self.num_codes]
        token_at = [-1]
        for tid, codes in enumerate(self.tokens):
            node = 0
            for c in codes:
                if child[node][c] < 0:
                    child[node][c] = len(child)
                    child.append([-1] * self.num_codes)
                    token_at.append(-1)
                node = child[node][c]
            token_at[node] = tid
        self._child = np.asarray(child, dtype=np.int64)
        self._token_at = np.asarray(token_at, dtype=np.int64)
        self._max_len = max(len(t) for t in self.tokens)

    def relabel(self, codes: Sequence[int] | np.ndarray, mode: RelabelMode = "greedy") -> np.ndarray:
        """One target token id per step of a code sequence (see the module docstring)."""
        arr = np.asarray(codes, dtype=np.int64)
        if arr.ndim != 1:
            raise ValueError(f"relabel takes one code sequence (1-d), got shape {arr.shape}")
        if arr.size and (arr.min() < 0 or arr.max() >= self.num_codes):
            raise ValueError(f"codes must lie in [0, {self.num_codes})")
        if mode == "greedy":
            return self._relabel_greedy(arr)
        if mode == "bpe_first":
            return self._relabel_bpe_first(arr)
        raise ValueError(f"relabel mode must be 'greedy' or 'bpe_first', got {mode!r}")

    def _relabel_greedy(self, codes: np.ndarray) -> np.ndarray:
        return self._relabel_greedy_bounded(codes, np.full(codes.size, codes.size, dtype=np.int64))

    def _relabel_bpe_first(self, codes: np.ndarray) -> np.ndarray:
        if not self.uses_bpe:
            return codes.copy()  # without merges every token is one code
        if self._bpe is None:
            from tokenizers import Tokenizer

            self._bpe = Tokenizer.from_str(self.bpe_json)
        text = codes_to_text(codes)
        encodings = self._bpe.encode_batch([text[t:] for t in range(len(text))])
        return np.array([self._index[text_to_codes(e.tokens[0])] for e in encodings], dtype=np.int64)

    def relabel_many(
        self, sequences: Iterable[Sequence[int]], mode: RelabelMode = "greedy"
    ) -> list[np.ndarray]:
        """:meth:`relabel` over many trajectories (greedy: one vectorized pass over their concatenation)."""
        seqs = [np.asarray(s, dtype=np.int64) for s in sequences]
        if mode != "greedy" or not seqs:
            return [self.relabel(s, mode) for s in seqs]
        # One pass over the concatenation; `limit` stops a match from running into the next trajectory.
        lengths = np.array([s.size for s in seqs])
        ends = np.cumsum(lengths)
        flat = np.concatenate(seqs)
        limit = np.repeat(ends, lengths)  # first index past each position's own trajectory
        out = self._relabel_greedy_bounded(flat, limit)
        return np.split(out, ends[:-1])

    def _relabel_greedy_bounded(self, codes: np.ndarray, limit: np.ndarray) -> np.ndarray:
        """Walk the trie from every position at once, one depth per step; remember the deepest token."""
        n = codes.size
        best = np.full(n, -1, dtype=np.int64)
        node = np.zeros(n, dtype=np.int64)
        alive = np.arange(n)
        for depth in range(self._max_len):
            alive = alive[alive + depth < limit[alive]]
            if alive.size == 0:
                break
            nxt = self._child[node[alive], codes[alive + depth]]
            keep = nxt >= 0
            alive, nxt = alive[keep], nxt[keep]
            node[alive] = nxt
            hit = self._token_at[nxt]
            found = hit >= 0
            best[alive[found]] = hit[found]
        return best

    def encode(self, codes: Sequence[int]) -> list[int]:
        """Tokenize a whole code sequence left to right by greedy longest match."""
        labels = self.relabel(codes, "greedy")
        out, t = [], 0
        while t < len(labels):
            out.append(int(labels[t]))
            t += len(self.tokens[labels[t]])
        return out
