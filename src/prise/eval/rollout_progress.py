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
    """Says what one evaluation rolls out when it starts (one line, then the bar), and counts
    its episodes as they end.

    Args:
        label: what is evaluated, e.g. ``eval step 2000`` (starts every line it prints).
        tasks: tasks evaluated.
        episodes_per_task: episodes of each task.
        played: episodes of each task played here (default: all; a DDP rank plays its share).
        show: say anything at all (off on DDP ranks other than 0).
        console: where to draw the bar (default: stderr, when it is a terminal).
    """

    def __init__(
        self,
        label: str,
        tasks: int,
        episodes_per_task: int,
        played: int | None = None,
        show: bool = True,
        console: Console | None = None,
    ) -> None:
        self.label, self.tasks, self.episodes_per_task, self.show = label, tasks, episodes_per_task, show
        self.episodes = tasks * (episodes_per_task if played is None else played)
        self.done, self.successes = 0, 0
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
        self._task = self._bar.add_task(label, total=self.episodes, successes=0)

    def __enter__(self) -> RolloutProgress:
        if self.show:  # logs get this line; a terminal also gets the bar
            what = f"{self.tasks} task(s) x {self.episodes_per_task} episode(s)"
            print(f"{self.label}: rolling out {what} ...", flush=True)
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
