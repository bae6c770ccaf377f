"""`prise eval --ckpt_path X` (or `--pretrained DIR`, a folder of `prise export`): evaluate any
checkpoint by rollouts, from the checkpoint alone.

The checkpoint rebuilds its module (network spec, weights, vocabulary) and names its tasks and
environments, so no config and no demo file is needed. The result goes to a new file beside the
run's ``eval/results.json`` (never over it) and is printed as a table.

    prise eval \\
        --ckpt_path runs/metaworld_fewshot_state/prise-metaworld-hand-insert-s0/checkpoints/last.ckpt \\
        --episodes 40 --workers 1
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from prise.cli.argument_parser import PriseArgumentParser
from prise.core.atomic_write import free_path
from prise.core.file_hash import file_hash
from prise.eval.provenance import run_provenance
from prise.eval.results import RESULTS_FILE, Evaluation, ResultsError, ResultsFile, TaskResult
from prise.eval.rollout_progress import RolloutProgress, evaluation_line
from prise.eval.rollouts import TaskEnvs, evaluate
from prise.policies.loading import load_policy
from prise.policies.pretrained_folder import WEIGHTS, PretrainedFolderError, load_pretrained


def _agent_options(args: argparse.Namespace) -> dict[str, int]:
    return {} if args.max_open_loop is None else {"max_open_loop": args.max_open_loop}


def table(result: Evaluation) -> str:
    """The evaluation as a markdown table (never wrapped or truncated); a chunk planner's also
    says how many of its planned chunks decoded from malformed token sequences."""
    planned = any(r.plans is not None for r in result.tasks.values())
    extra = " malformed plans |" if planned else ""
    lines = [f"| task | success % | episodes | mean length |{extra}", "|---|---|---|---|" + "---|" * planned]
    for task, r in result.tasks.items():
        row = f"| {task} | {100 * r.success_rate:.1f} | {r.episodes} | {r.mean_length:.1f} |"
        lines.append(row + (f" {r.malformed_plans} of {r.plans} |" if planned else ""))
    lines.append(f"| **mean** | **{100 * result.mean_success:.1f}** | | |" + " |" * planned)
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = PriseArgumentParser(
        prog="prise eval", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--ckpt_path", help="a checkpoint written by `prise fit`")
    source.add_argument("--pretrained", type=Path, help="a policy folder written by `prise export`")
    parser.add_argument("--episodes", type=int, default=10, help="episodes per task (default: 10)")
    parser.add_argument("--workers", type=int, default=None, help="env worker processes (default: cores - 1)")
    parser.add_argument(
        "--num_envs", type=int, default=10, help="environments stepped together (default: 10)"
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=2000,
        help="evaluation seed (default: 2000, the test episodes' seed of training; 1000 replays the "
        "validation episodes that picked its checkpoint, which overstate a picked one's success)",
    )
    parser.add_argument("--tasks", nargs="+", help="tasks to evaluate (default: the checkpoint's)")
    parser.add_argument("--max_steps", type=int, help="episode step limit (default: the environment's)")
    parser.add_argument("--max_open_loop", type=int, help="skill policies: codes played before re-planning")
    parser.add_argument("--device", default="cpu", help="where the policy runs (default: cpu)")
    parser.add_argument("--out", type=Path, help="results file (default: beside the run's eval/results.json)")
    args = parser.parse_args(argv)
    try:
        if args.pretrained is not None:
            policy, checkpoint = load_pretrained(args.pretrained, args.device)
        else:
            policy, checkpoint = load_policy(args.ckpt_path, args.device)
        known = {t.name: t for t in policy.eval_tasks}
        names = args.tasks or list(known)
        missing = [t for t in names if t not in known]
        if missing or not names:
            raise ValueError(f"tasks {missing or names} are not in the checkpoint; it has {list(known)}")
        step = int(checkpoint.get("global_step", 0))
        envs = TaskEnvs(args.workers)
        progress = RolloutProgress(f"eval step {step}", len(names), args.episodes)
        try:
            with progress:
                rollouts = evaluate(
                    policy,
                    [known[t] for t in names],
                    list(range(args.episodes)),
                    args.seed,
                    envs,
                    args.num_envs,
                    args.max_steps,
                    _agent_options(args),
                    progress=progress,
                )
        finally:
            envs.close()
    except (FileNotFoundError, ValueError, NotImplementedError, PretrainedFolderError) as err:
        print(f"prise: error: {err}", file=sys.stderr)
        return 1
    tasks = {t: TaskResult.of(rollouts.episodes[t], rollouts.plans.get(t)) for t in names}
    result = Evaluation(int(checkpoint.get("epoch", 0)), step, tasks, "eval")
    if args.pretrained is not None:  # the folder's own eval/
        ckpt = (args.pretrained / WEIGHTS).resolve()
        run = args.pretrained.resolve()
    else:
        ckpt = Path(args.ckpt_path).resolve()
        run = ckpt.parent.parent if ckpt.parent.name == "checkpoints" else ckpt.parent
    out = args.out or free_path(run / "eval" / f"eval-step{step}-{args.episodes}ep-seed{args.seed}.json")
    if out.exists():
        print(f"prise: error: {out} exists; choose another --out", file=sys.stderr)
        return 1
    seed, finished = -1, False  # the training seed and state, as the run's own results say
    try:
        trained = ResultsFile.read(run / "eval" / RESULTS_FILE)
        seed, finished = trained.seed, trained.finished
    except ResultsError:
        pass
    evaluation = {
        "episodes_per_task": args.episodes,
        "seed": args.seed,
        "max_steps": args.max_steps,
        "agent_options": dict(sorted(_agent_options(args).items())),
        "envs": {t: known[t].env_args.get("env_name", t) for t in names},
    }
    provenance = {**run_provenance([], None, evaluation), "checkpoint": file_hash(ckpt)}
    ResultsFile(
        policy.method_name, seed, args.episodes, args.seed, finished, [result], provenance=provenance
    ).write(out)
    print(evaluation_line(f"eval step {step}", result.mean_success, len(names), progress.seconds))
    print(table(result))
    print(f"\nwritten: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
