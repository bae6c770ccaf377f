"""Why a skill-token policy does what it does: evidence on its demos and in its rollouts.

Issue 15's item 4 asks, when PRISE does not beat PRISE without BPE, for evidence rather than
tuning. A few-shot `SkillPolicy` checkpoint is measured on the demos it was fine-tuned on and in
a few rollouts:

- **the demos against the pretraining vocabulary**: the length of each step's relabeled target
  token (Zheng et al., 2024, Sec. 4.3), the share of steps whose longest matching token is a
  single code (the vocabulary does not cover the new task there), and BPE's codes per token on
  these demos beside the pretraining corpus's;
- **relabel accuracy**: how often ``argmax pi(z_t)`` is the target token, how often its first
  code is the demo's code (the action actually played at t), and how often its codes are a prefix
  of the demo's codes (a plausible plan, just shorter or different in length);
- **decoder error by position within a token**: ``|psi(z_{t+i}, xi[i]) - a_{t+i}|`` for pi's
  token xi at each step, by position i. Few-shot fine-tuning (``loss_ft_decoder``, Eq. 6) only
  covers positions ``i < K``; beyond K the decoder plays codes it was never fine-tuned on for
  this task. Measured on demo states, so it is what an open-loop token would cost if the robot
  stayed on the demo's path;
- **the tokens pi picks in rollouts**: their lengths, and the share of steps played at a position
  ``>= K`` within their token.

Nothing here changes a setting: the numbers describe a trained policy.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch

from prise.actions.episode_codes import encode_episodes
from prise.actions.skill_tokenizer import SkillTokenizer
from prise.policies.prise.agent import SkillAgent


def length_histogram(lengths: Iterable[int]) -> dict[int, int]:
    """``{length: count}``, sorted by length."""
    return dict(sorted(Counter(int(n) for n in lengths).items()))


def histogram_mean(hist: dict[int, int]) -> float:
    total = sum(hist.values())
    return float(sum(k * v for k, v in hist.items()) / total) if total else float("nan")


def beyond_horizon_share(played_lengths: Sequence[int], horizon: int) -> float:
    """The share of steps played at a position ``>= horizon`` within their token, when tokens of
    these lengths are played to their end (a token of length L plays ``max(0, L - K)`` such steps)."""
    steps = int(sum(played_lengths))
    return float(sum(max(0, int(n) - horizon) for n in played_lengths) / steps) if steps else float("nan")


def played_segments(picks: np.ndarray, lengths: np.ndarray) -> list[int]:
    """Lengths of the tokens played through an episode when the pick at each step is ``picks[t]``
    and a token is played to its end before the next pick (as `SkillAgent` does); the last one is
    cut at the episode's end."""
    out, t, n = [], 0, len(picks)
    while t < n:
        length = int(lengths[picks[t]])
        out.append(min(length, n - t))
        t += length
    return out


def is_prefix(token: Sequence[int], codes: np.ndarray, t: int) -> bool:
    """Whether ``token`` matches ``codes[t:]`` as far as the episode goes."""
    rest = codes[t : t + len(token)]
    return bool(np.array_equal(np.asarray(token[: len(rest)]), rest))


@dataclass
class DemoDiagnosis:
    """What a skill-token policy does on demonstrations (every field is over all their steps).

    Attributes:
        episodes: demos measured.
        steps: their steps.
        target_lengths: ``{length: steps}`` of the relabeled target tokens.
        single_code_share: share of steps whose target token is one code.
        bpe_codes_per_token: codes per token when BPE encodes these demos' code sequences.
        relabel_accuracy: share of steps where ``argmax pi(z_t)`` is the target token.
        first_code_accuracy: share of steps where pi's token starts with the demo's code.
        prefix_consistency: share of steps where pi's token is a prefix of the demo's codes.
        pick_lengths: ``{length: steps}`` of pi's token at each step.
        played_lengths: ``{length: tokens}`` of the tokens played through the demos (see
            `played_segments`).
        beyond_horizon_share: share of the played steps at a position ``>= K`` in their token.
        reconstruction_l1: mean ``|psi(z_t, c_t) - a_t|`` with the demo's own code at each step.
        decoder_l1_by_position: mean ``|psi(z_{t+i}, xi[i]) - a_{t+i}|`` of pi's token xi, by i.
        decoder_count_by_position: how many (step, position) pairs each mean is over.
    """

    episodes: int = 0
    steps: int = 0
    target_lengths: dict[int, int] = field(default_factory=dict)
    single_code_share: float = float("nan")
    bpe_codes_per_token: float = float("nan")
    relabel_accuracy: float = float("nan")
    first_code_accuracy: float = float("nan")
    prefix_consistency: float = float("nan")
    pick_lengths: dict[int, int] = field(default_factory=dict)
    played_lengths: dict[int, int] = field(default_factory=dict)
    beyond_horizon_share: float = float("nan")
    reconstruction_l1: float = float("nan")
    decoder_l1_by_position: list[float] = field(default_factory=list)
    decoder_count_by_position: list[int] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class _Sums:
    """Running sums of the per-step measures over episodes."""

    def __init__(self) -> None:
        self.targets: list[int] = []
        self.picks: list[int] = []
        self.played: list[int] = []
        self.hits = self.first = self.prefix = self.steps = self.episodes = 0
        self.codes = self.tokens = 0
        self.recon_sum = 0.0
        self.err_sum: np.ndarray = np.zeros(0)
        self.err_count: np.ndarray = np.zeros(0, dtype=np.int64)

    def add_errors(self, positions: np.ndarray, errors: np.ndarray) -> None:
        size = int(positions.max()) + 1 if len(positions) else 0
        if size > len(self.err_sum):
            self.err_sum = np.pad(self.err_sum, (0, size - len(self.err_sum)))
            self.err_count = np.pad(self.err_count, (0, size - len(self.err_count)))
        np.add.at(self.err_sum, positions, errors)
        np.add.at(self.err_count, positions, 1)


def _position_pairs(
    picks: np.ndarray, tokenizer: SkillTokenizer
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every ``(step t + i, code xi[i], position i)`` of pi's token xi at every step t, cut at the
    episode's end."""
    n = len(picks)
    steps, codes, positions = [], [], []
    for t, token in enumerate(picks.tolist()):
        seq = tokenizer.token_codes(int(token))[: n - t]
        steps += range(t, t + len(seq))
        codes += seq
        positions += range(len(seq))
    as_array = lambda v: np.asarray(v, dtype=np.int64)  # noqa: E731
    return as_array(steps), as_array(codes), as_array(positions)


@torch.no_grad()
def _l1(
    policy: Any, z: torch.Tensor, codes: np.ndarray, actions: torch.Tensor, chunk: int = 8192
) -> np.ndarray:
    """Per-row mean absolute error of ``psi(z, e_code)`` against ``actions``, in chunks."""
    out = []
    for s in range(0, len(codes), chunk):
        c = torch.as_tensor(codes[s : s + chunk], device=z.device)
        pred = policy.decode(z[s : s + chunk], c).float()
        out.append((pred - actions[s : s + chunk].float()).abs().mean(-1).cpu().numpy())
    return np.concatenate(out) if out else np.zeros(0)


@torch.no_grad()
def diagnose_demos(policy: Any, episodes: Any, device: torch.device | str = "cpu") -> DemoDiagnosis:
    """Measure a `SkillPolicy` (in eval mode) on demo episodes (a `DemoEpisodeDataset`).

    Args:
        policy: the skill-token policy (its frozen stage-I network, token head and decoder).
        episodes: whole demonstrations, unaugmented, as stage II and relabeling read them.
        device: where the policy runs.
    """
    device = torch.device(device)
    tokenizer: SkillTokenizer = policy.tokenizer
    lengths = tokenizer.token_lengths
    horizon = int(policy.hparams.horizon)
    sums = _Sums()
    for ep, codes, z_np in encode_episodes(
        policy.encoder, policy.actions, episodes, device, "diagnosing demos", latents=True
    ):
        assert z_np is not None
        z = torch.as_tensor(z_np, device=device)
        actions = ep["actions"].to(device)
        targets = tokenizer.relabel(codes, policy.hparams.relabel)
        picks = policy.pick_tokens(z).cpu().numpy()
        sums.episodes += 1
        sums.steps += len(codes)
        sums.targets += lengths[targets].tolist()
        sums.picks += lengths[picks].tolist()
        sums.played += played_segments(picks, lengths)
        sums.hits += int((picks == targets).sum())
        sums.first += sum(tokenizer.token_codes(int(p))[0] == c for p, c in zip(picks, codes, strict=True))
        sums.prefix += sum(is_prefix(tokenizer.token_codes(int(p)), codes, t) for t, p in enumerate(picks))
        if tokenizer.uses_bpe:
            sums.codes, sums.tokens = sums.codes + len(codes), sums.tokens + len(tokenizer.encode(codes))
        sums.recon_sum += float(_l1(policy, z, codes, actions).sum())
        steps, seq, positions = _position_pairs(picks, tokenizer)
        idx = torch.as_tensor(steps, device=device)
        sums.add_errors(positions, _l1(policy, z[idx], seq, actions[idx]))
    if not sums.steps:
        return DemoDiagnosis()
    target_hist = length_histogram(sums.targets)
    with np.errstate(invalid="ignore", divide="ignore"):
        by_position = (sums.err_sum / sums.err_count).tolist()
    return DemoDiagnosis(
        episodes=sums.episodes,
        steps=sums.steps,
        target_lengths=target_hist,
        single_code_share=target_hist.get(1, 0) / sums.steps,
        bpe_codes_per_token=sums.codes / sums.tokens if sums.tokens else float("nan"),
        relabel_accuracy=sums.hits / sums.steps,
        first_code_accuracy=sums.first / sums.steps,
        prefix_consistency=sums.prefix / sums.steps,
        pick_lengths=length_histogram(sums.picks),
        played_lengths=length_histogram(sums.played),
        beyond_horizon_share=beyond_horizon_share(sums.played, horizon),
        reconstruction_l1=sums.recon_sum / sums.steps,
        decoder_l1_by_position=by_position,
        decoder_count_by_position=sums.err_count.tolist(),
    )


class RecordingSkillAgent(SkillAgent):
    """A `SkillAgent` that logs ``(episode, token)`` for every token pi picks.

    Episodes are told apart as `prise.envs.episode_runner.run_episodes` plays them: environment
    ``s`` of ``n`` plays episodes ``s, s + n, s + 2n, ...`` of its list, one after another, and is
    ``restart`` ed between them.

    Args:
        log: where the ``(episode, token)`` pairs go.
        *args: as `SkillAgent`.
    """

    def __init__(self, log: list[tuple[int, int]], *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.log, self.n, self.restarts = log, 0, [0]

    def reset(self, n: int) -> None:
        super().reset(n)
        self.n, self.restarts = n, [0] * n

    def restart(self, idx: Sequence[int]) -> None:
        super().restart(idx)
        for i in idx:
            self.restarts[i] += 1

    def picked(self, env: int, token: int) -> None:
        self.log.append((env + self.restarts[env] * self.n, token))


class TokenRecorder:
    """Stands in for a skill-token policy in `prise.eval.rollouts.evaluate` (which only calls
    ``make_agent``, once per task, in order) and keeps, per task, the ``(episode, token)`` of every
    token pi picks.

    Args:
        policy: a `SkillPolicy`.
    """

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.picks: list[list[tuple[int, int]]] = []  # per task, in evaluate's order

    def make_agent(self, task_emb: Any, max_open_loop: int | None = None) -> RecordingSkillAgent:
        self.picks.append([])
        p = self.policy
        return RecordingSkillAgent(self.picks[-1], p, task_emb, p.encoder.history, max_open_loop, p.device)


@dataclass
class RolloutTokens:
    """The tokens pi picked in rollouts, over all episodes and split by their outcome.

    Attributes:
        episodes: episodes played (all tasks).
        success_rate: their success rate.
        picks: tokens picked.
        picked_lengths: ``{length: picks}``.
        beyond_horizon_share: share of played steps at a position ``>= K`` in their token
            (tokens counted in full; the last one of an episode may be cut).
        mean_length_successes: mean picked token length in successful episodes.
        mean_length_failures: the same in failed ones.
        picks_per_episode_successes: tokens picked per successful episode.
        picks_per_episode_failures: the same per failed one.
    """

    episodes: int
    success_rate: float
    picks: int
    picked_lengths: dict[int, int]
    beyond_horizon_share: float
    mean_length_successes: float
    mean_length_failures: float
    picks_per_episode_successes: float
    picks_per_episode_failures: float

    @staticmethod
    def of(
        picks: Sequence[Sequence[tuple[int, int]]],
        outcomes: Sequence[Sequence[bool]],
        lengths: np.ndarray,
        horizon: int,
    ) -> RolloutTokens:
        """From each task's ``(episode, token)`` picks and its episodes' successes (by position)."""
        played, by_outcome = [], {True: [], False: []}
        for task_picks, task_outcomes in zip(picks, outcomes, strict=True):
            for episode, token in task_picks:
                played.append(int(lengths[token]))
                by_outcome[bool(task_outcomes[episode])].append(int(lengths[token]))
        n_ok = sum(sum(map(bool, o)) for o in outcomes)
        n_all = sum(len(o) for o in outcomes)
        mean = lambda v: float(np.mean(v)) if v else float("nan")  # noqa: E731
        per = lambda v, n: len(v) / n if n else float("nan")  # noqa: E731
        return RolloutTokens(
            episodes=n_all,
            success_rate=n_ok / n_all if n_all else float("nan"),
            picks=len(played),
            picked_lengths=length_histogram(played),
            beyond_horizon_share=beyond_horizon_share(played, horizon),
            mean_length_successes=mean(by_outcome[True]),
            mean_length_failures=mean(by_outcome[False]),
            picks_per_episode_successes=per(by_outcome[True], n_ok),
            picks_per_episode_failures=per(by_outcome[False], n_all - n_ok),
        )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
