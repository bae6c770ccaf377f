"""What `prise diagnose` measures of one few-shot checkpoint (`diagnose_checkpoint`), and its
report: the markdown tables and the figure (see `prise.policies.prise.diagnosis` for the
measurements themselves)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from prise.data.checkpoint_data import datamodule_of
from prise.eval.rollout_progress import RolloutProgress, evaluation_line
from prise.eval.rollouts import TaskEnvs, evaluate
from prise.policies.loading import load_policy
from prise.policies.prise.diagnosis import RolloutTokens, TokenRecorder, diagnose_demos, histogram_mean
from prise.report.figures import new_figure, save_figure

POSITIONS_SHOWN = 12  # decoder error columns in the markdown (the JSON has every position)


def pretraining_codes_per_token(stage1_path: str) -> float | None:
    """BPE's codes per token on the pretraining corpus, from the stage-I run's vocabulary stats
    (``skill_vocabulary_stats[-vocabN].json``), or ``None`` when the file is not there."""
    path = Path(stage1_path)
    suffix = path.stem.removeprefix("prise_stage1")  # "" or "-vocab100" (`prise tokenize`)
    stats = path.parent.parent / f"skill_vocabulary_stats{suffix}.json"
    try:
        return float(json.loads(stats.read_text())["compression_ratio"])
    except (OSError, ValueError, KeyError):
        return None


def diagnose_checkpoint(
    ckpt: Path,
    episodes: int,
    seed: int,
    envs: TaskEnvs | None,
    num_envs: int,
    max_steps: int | None,
    max_open_loop: int | None,
    data_dir: str | None,
    max_demos: int | None,
    device: str,
) -> dict[str, Any]:
    """Everything `prise diagnose` measures for one checkpoint, as a JSON-ready dict."""
    policy, checkpoint = load_policy(ckpt, device)
    if not hasattr(policy, "tokenizer") or not hasattr(policy, "pick_tokens"):
        raise ValueError(
            f"{ckpt}: a {type(policy).__name__} checkpoint; `prise diagnose` measures skill-token "
            "policies (SkillPolicy: PRISE, PRISE w/o BPE)"
        )
    dm = datamodule_of(checkpoint, ckpt, data_dir=data_dir, max_demos_per_task=max_demos)
    demos = diagnose_demos(policy, dm.episodes("train"), device)
    stage1 = policy.hparams.stage1
    horizon = int(policy.hparams.horizon)
    row: dict[str, Any] = {
        "run": ckpt.parent.parent.name,
        "checkpoint": str(ckpt),
        "step": int(checkpoint.get("global_step", -1)),
        "method": policy.method_name,
        "tasks": [t.name for t in policy.eval_tasks],
        "vocab_size": len(policy.tokenizer),
        "horizon": horizon,
        "stage1_checkpoint": stage1.get("path"),
        "pretraining_codes_per_token": pretraining_codes_per_token(stage1.get("path") or "")
        if policy.tokenizer.uses_bpe
        else None,
        "demos": demos.to_dict(),
        "rollouts": None,
    }
    if episodes and envs is not None:
        recorder = TokenRecorder(policy)
        label = f"{ckpt.parent.parent.name} step {row['step']}"
        progress = RolloutProgress(label, len(policy.eval_tasks), episodes)
        with progress:
            played = evaluate(
                recorder,
                policy.eval_tasks,
                list(range(episodes)),
                seed,
                envs,
                num_envs,
                max_steps,
                {"max_open_loop": max_open_loop} if max_open_loop else None,
                progress=progress,
            )
        outcomes = [[bool(r[1]) for r in played.episodes[t.name]] for t in policy.eval_tasks]
        mean = float(np.mean([np.mean(o) for o in outcomes]))
        print(evaluation_line(label, mean, len(outcomes), progress.seconds), flush=True)
        lengths = policy.tokenizer.token_lengths
        if max_open_loop:
            lengths = np.minimum(lengths, max_open_loop)  # what the agent queues of each token
        rollouts = RolloutTokens.of(recorder.picks, outcomes, lengths, horizon)
        row["rollouts"] = rollouts.to_dict() | {
            "seed": seed,
            "max_steps": max_steps,
            "max_open_loop": max_open_loop,
        }
    return row


def _pct(x: float | None) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.1f}"


def _num(x: float | None, digits: int = 2) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def _episodes(rollouts: dict[str, Any]) -> str:
    if not rollouts:
        return "–"
    return f"{rollouts['episodes']} ({rollouts.get('max_open_loop') or 'whole token'})"


def _mean_length(hist: dict[Any, int] | None) -> float | None:
    return None if not hist else histogram_mean({int(k): v for k, v in hist.items()})


def markdown(rows: list[dict[str, Any]], command: str) -> str:
    """The three tables of a diagnosis: demos vs vocabulary, the policy's choices, decoder error."""
    out = [
        "# Skill-token diagnosis",
        "",
        f"`{command}`",
        "",
        "## The demos against the pretraining vocabulary",
        "",
        "| run | method | \\|V\\| | K | demos | steps | mean target length | single-code steps % "
        "| BPE codes/token (demos) | (pretraining) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        d = r["demos"]
        out.append(
            f"| {r['run']} | {r['method']} | {r['vocab_size']} | {r['horizon']} | {d['episodes']} "
            f"| {d['steps']} "
            f"| {_num(_mean_length(d['target_lengths']))} | {_pct(d['single_code_share'])} "
            f"| {_num(d['bpe_codes_per_token'])} | {_num(r['pretraining_codes_per_token'])} |"
        )
    out += [
        "",
        "## What pi picks",
        "",
        "Relabel accuracy: argmax pi(z_t) is the target token; first code: its first code is the demo's; "
        "prefix: its codes are a prefix of the demo's. Played: tokens played to their end through "
        "the demos (demo states) or in rollouts; beyond K: share of played steps at a position >= K "
        "within their token (codes the few-shot decoder loss never covered).",
        "",
        "| run | relabel acc % | first code % | prefix % | played length (demos) | beyond K % (demos) "
        "| rollouts (open loop) | success % | picked length (rollouts) | beyond K % (rollouts) "
        "| picked length: successes / failures | picks per episode: successes / failures |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        d, ro = r["demos"], r["rollouts"] or {}
        out.append(
            f"| {r['run']} | {_pct(d['relabel_accuracy'])} | {_pct(d['first_code_accuracy'])} "
            f"| {_pct(d['prefix_consistency'])} | {_num(_mean_length(d['played_lengths']))} "
            f"| {_pct(d['beyond_horizon_share'])} | {_episodes(ro)} | {_pct(ro.get('success_rate'))} "
            f"| {_num(_mean_length(ro.get('picked_lengths')))} | {_pct(ro.get('beyond_horizon_share'))} "
            f"| {_num(ro.get('mean_length_successes'))} / {_num(ro.get('mean_length_failures'))} "
            f"| {_num(ro.get('picks_per_episode_successes'), 1)} "
            f"/ {_num(ro.get('picks_per_episode_failures'), 1)} |"
        )
    width = min(POSITIONS_SHOWN, max((len(r["demos"]["decoder_l1_by_position"]) for r in rows), default=0))
    out += [
        "",
        "## Decoder error by position within pi's token (mean L1 per action dimension, demo states)",
        "",
        "| run | own code | " + " | ".join(f"pos {i}" for i in range(width)) + " |",
        "|---|---|" + "---|" * width,
    ]
    for r in rows:
        d = r["demos"]
        cells = [_num(v, 3) for v in d["decoder_l1_by_position"][:width]]
        cells += ["–"] * (width - len(cells))
        out.append(f"| {r['run']} | {_num(d['reconstruction_l1'], 3)} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def figure(rows: list[dict[str, Any]], path: Path) -> Path:
    """Left: share of steps by target token length (demos) and by picked token length (rollouts);
    right: decoder error by position within pi's token, K marked."""
    fig = new_figure((11, 4))
    left, right = fig.subplots(1, 2)
    for k, r in enumerate(rows):
        color = f"C{k % 10}"
        for hist, style, what in (
            (r["demos"]["target_lengths"], "-", "demo targets"),
            ((r["rollouts"] or {}).get("picked_lengths"), "--", "rollout picks"),
        ):
            if hist:
                lengths = np.array([int(n) for n in hist])
                weights = np.array(list(hist.values()), dtype=float) * lengths  # steps, not tokens
                left.plot(
                    lengths,
                    weights / weights.sum(),
                    style,
                    color=color,
                    marker=".",
                    label=f"{r['run']} {what}",
                )
        errors = r["demos"]["decoder_l1_by_position"]
        right.plot(range(len(errors)), errors, "-o", color=color, markersize=3, label=r["run"])
    if rows:
        right.axvline(rows[0]["horizon"] - 0.5, color="grey", linestyle=":", label="K (fine-tuned positions)")
    left.set(xlabel="token length (codes)", ylabel="share of steps", title="token lengths")
    right.set(xlabel="position within pi's token", ylabel="L1 per action dim", title="decoder error")
    left.legend(fontsize=6)
    right.legend(fontsize=6)
    fig.tight_layout()
    return save_figure(fig, path)
