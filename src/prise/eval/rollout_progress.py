"""`RolloutProgress`: a live bar of the episodes an evaluation has played, and the one line that
says how it went.

Rollouts take seconds to minutes and, during training, the training bar stands still meanwhile;
the bar shows episodes done and successes so far. It is drawn on a terminal only and goes away
when the evaluation ends (logs and captured output get just the summary line).
"""

from __future__ import annotations

import sys
import time
from types import TracebackType

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from prise.envs.episode_runner import EpisodeResult


class RolloutProgress:
    """Counts the episodes of one evaluation as they end.

    Args:
        label: what is evaluated, e.g. ``eval step 2000`` (starts the bar and the summary line).
        episodes: episodes the evaluation plays (all tasks together).
        show: draw the bar (off on DDP ranks other than 0).
        console: where to draw it (default: stderr, when it is a terminal).
    """

    def __init__(self, label: str, episodes: int, show: bool = True, console: Console | None = None) -> None:
        self.label, self.episodes, self.done, self.successes = label, episodes, 0, 0
        self.started = time.perf_counter()
        console = console or Console(file=sys.stderr)
        self._bar = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("episodes, {task.fields[successes]} succeeded"),
            TimeElapsedColumn(),
            console=console,
            transient=True,
            disable=not show or not console.is_terminal,
        )
        self._task = self._bar.add_task(label, total=episodes, successes=0)

    def __enter__(self) -> RolloutProgress:
        self.started = time.perf_counter()
        self._bar.start()
        return self

    def __exit__(
        self, kind: type[BaseException] | None, err: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._bar.stop()

    def __call__(self, result: EpisodeResult) -> None:
        """One episode ended."""
        self.done += 1
        self.successes += bool(result.success)
        self._bar.update(self._task, completed=self.done, successes=self.successes)

    @property
    def seconds(self) -> float:
        """Wall time since the evaluation started."""
        return time.perf_counter() - self.started


def evaluation_line(
    label: str, mean_success: float, tasks: int, seconds: float, best: float | None = None
) -> str:
    """``eval step S: mean success X% over T task(s) (best so far Y%), N s``: what every tool prints
    after an evaluation."""
    best_text = "" if best is None else f" (best so far {100 * best:.1f}%)"
    return f"{label}: mean success {100 * mean_success:.1f}% over {tasks} task(s){best_text}, {seconds:.0f} s"
