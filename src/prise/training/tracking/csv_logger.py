"""`RunCSVLogger`: Lightning's CSV logger, but a run's history is only ever added to.

Lightning's writer deletes ``metrics.csv`` when it opens a non-empty folder, so a resumed fit
(``--ckpt_path last``) or a ``prise validate`` of the run's checkpoint used to wipe the rows of
the training so far. This one appends (keeping the old header's columns), and `prise` gives
``validate``/``test`` files of their own (``metrics_validate.csv``, ``hparams_validate.yaml``).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

from lightning.fabric.loggers.logger import rank_zero_experiment
from lightning.pytorch.loggers import CSVLogger
from lightning.pytorch.loggers.csv_logs import ExperimentWriter
from lightning.pytorch.utilities import rank_zero_only

from prise.core.atomic_write import atomic_path


class AppendingExperimentWriter(ExperimentWriter):
    """Appends to ``metrics_file`` in ``log_dir`` (creating it if new); never deletes it.

    Args:
        log_dir: the run folder.
        metrics_file: the metrics file's name.
        hparams_file: the hyperparameters file's name.
    """

    def __init__(
        self, log_dir: str, metrics_file: str = "metrics.csv", hparams_file: str = "hparams.yaml"
    ) -> None:
        # instance attributes shadow the class constants the base class builds its paths from
        self.NAME_METRICS_FILE, self.NAME_HPARAMS_FILE = metrics_file, hparams_file
        super().__init__(log_dir)
        self._resumed = os.path.isfile(self.metrics_file_path)
        if self._resumed:  # continue its columns, so old rows keep theirs
            with open(self.metrics_file_path, newline="") as f:
                self.metrics_keys = list(next(csv.reader(f), []))

    def log_metrics(self, metrics_dict: dict[str, float], step: int | None = None) -> None:
        if self._resumed and step is not None:
            self._resumed = False
            self._set_aside_rows_from(step)
        super().log_metrics(metrics_dict, step)

    def _set_aside_rows_from(self, step: int) -> None:
        """A run resumed from its checkpoint logs again the steps a killed run had logged after
        that checkpoint: those old rows move to ``<metrics>.superseded.csv`` (kept, not lost), so
        each step has the resumed run's row only."""
        path = Path(self.metrics_file_path)
        with path.open(newline="") as f:
            rows = list(csv.DictReader(f))
        old = [r for r in rows if (r.get("step") or "").isdigit() and int(r["step"]) >= step]
        if not old:
            return
        aside = path.with_name(f"{path.stem}.superseded.csv")
        fields = list(dict.fromkeys([*(self.metrics_keys or []), *old[0].keys()]))
        new_file = not aside.exists()
        with aside.open("a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
            if new_file:
                writer.writeheader()
            writer.writerows(old)
        with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self.metrics_keys, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(r for r in rows if r not in old)

    def _check_log_dir_exists(self) -> None:
        # Overridden (no public switch exists): the base class deletes the metrics file here.
        return


class RunCSVLogger(CSVLogger):
    """A `CSVLogger` that writes into exactly ``folder`` and only appends to its files.

    Args:
        folder: the run folder (``log_dir``).
        metrics_file: the metrics file's name (``metrics.csv`` for fit).
        hparams_file: the hyperparameters file's name.
        flush_logs_every_n_steps: how often rows reach the file.
    """

    def __init__(
        self,
        folder: str | Path,
        metrics_file: str = "metrics.csv",
        hparams_file: str = "hparams.yaml",
        flush_logs_every_n_steps: int = 100,
    ) -> None:
        folder = Path(folder)
        super().__init__(
            folder.parent, name="", version=folder.name, flush_logs_every_n_steps=flush_logs_every_n_steps
        )
        self.metrics_file, self.hparams_file = metrics_file, hparams_file
        self._writer: AppendingExperimentWriter | None = None

    @property
    @rank_zero_experiment
    def experiment(self) -> Any:
        if self._writer is None:
            os.makedirs(self.log_dir, exist_ok=True)
            self._writer = AppendingExperimentWriter(self.log_dir, self.metrics_file, self.hparams_file)
        return self._writer

    @rank_zero_only
    def finalize(self, status: str) -> None:
        # the base class saves only a writer it made itself; this one is ours
        if self._writer is not None:
            self.save()
