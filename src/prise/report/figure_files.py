"""Where a report's figures go and how its markdown links them, for a report written with
``--out`` (figures beside it) and for a docs block (``--figures PREFIX``: figures at a prefix of
the block's choosing, linked relative to the doc). Both refuse to overwrite a file of a figure's
name that no report of ours links: what is there was made by someone else."""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from pathlib import Path

FIGURE_KINDS = ("bars", "intervals", "tasks", "tokens")  # `prise.report.figures`' plots
SUFFIX = {"bars": "", "intervals": "_intervals", "tasks": "_tasks", "tokens": "_tokens"}


@dataclass(frozen=True)
class FigureFiles:
    """The figures of one report: ``<prefix>.png`` (bars), ``<prefix>_intervals.png``,
    ``<prefix>_tasks.png`` and ``<prefix>_tokens.png``, linked from markdown in ``link_from``.

    Args:
        prefix: the figures' path without ``.png`` (``runs/x/report`` for ``--out runs/x/report.md``).
        link_from: the folder of the markdown that links them (links are relative to it).
    """

    prefix: Path
    link_from: Path

    @staticmethod
    def beside(out: Path) -> FigureFiles:
        """The figures of a report written to ``out``: beside it, named after it."""
        return FigureFiles(out.with_suffix(""), out.parent)

    def path(self, kind: str) -> Path:
        return self.prefix.with_name(f"{self.prefix.name}{SUFFIX[kind]}.png")

    def link(self, kind: str) -> str:
        """The markdown image link to one figure (also how a report of ours is recognized)."""
        figure = self.path(kind)
        return f"![{figure.stem}]({Path(os.path.relpath(figure, self.link_from)).as_posix()})"

    def check_ours(self, linking_text: str, kinds: tuple[str, ...] = FIGURE_KINDS) -> None:
        """Refuse (``ValueError``) when writing ``kinds`` would overwrite an existing file that
        ``linking_text`` (the report or doc block there now) does not link."""
        taken = [
            str(self.path(k)) for k in kinds if self.path(k).exists() and self.link(k) not in linking_text
        ]
        if taken:
            raise ValueError(
                f"the report's figures would overwrite {', '.join(taken)}, which no report links; "
                "choose another path, or move them away"
            )


def check_out_is_ours(out: Path) -> None:
    """Refuse an ``out`` that would overwrite something a report did not write: an existing file
    that is not a report (a report links its bar chart), or a file of a figure's name that the
    report there does not link. A report of ours is remade in place, with the figures it links."""
    if out.is_dir():
        raise ValueError(
            f"--out {out}: is a folder; give the markdown file to write, e.g. {out / 'report.md'}"
        )
    files, text = FigureFiles.beside(out), ""
    if out.exists():
        with contextlib.suppress(OSError, UnicodeDecodeError):  # unreadable: not a report of ours
            text = out.read_text(encoding="utf-8")
        if files.link("bars") not in text:
            raise ValueError(
                f"--out {out}: exists and is not a prise-report report; refusing to overwrite it "
                "(choose another --out, or move it away)"
            )
    try:
        files.check_ours(text)
    except ValueError as err:
        raise ValueError(f"--out {out}: {err}") from None
