"""Tables in the docs, generated from the archive: no number in docs without a file behind it.

A markdown file marks each generated table with a block; `update_docs` rewrites what is between the
markers, and ``check=True`` (CI's test) names every block whose committed text differs:

    <!-- prise-report: results/cpu_earlier/fewshot --paper metaworld -->
    (the report of those runs: `prise.report.tables.report`, arguments as `prise-report`'s)
    <!-- /prise-report -->

    <!-- include: results/cpu_earlier/ablations/horizon.md -->
    (an archived table, as the study wrote it from its runs)
    <!-- /include -->

Paths are relative to the repository root, so a fresh clone regenerates the same text. A report
block may also take ``--methods M...`` (only those methods' runs), ``--cost`` (the cost table,
with ``--pretrain DIR`` for stage I and II), ``--against DIR --labels THIS THAT`` (the paired
comparison with another archive, `prise.report.paired_comparison`) and ``--figures PREFIX`` (its
figures written at that prefix, e.g. ``docs/figures/representations``, and linked from the
block). The check compares the text, not the PNGs: a figure plots numbers the block's tables
print, so an unchanged block means unchanged figures, and the PNGs stay comparable across
matplotlib versions. Figures are rewritten only with their block (or when one is missing).

    prise-report --docs docs/*.md README.md           # rewrite the blocks
    prise-report --docs docs/*.md README.md --check   # exit 1 naming each stale block
"""

from __future__ import annotations

import argparse
import re
import shlex
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from prise.core.atomic_write import write_text_atomic
from prise.report.figure_files import FigureFiles
from prise.report.paired_comparison import DEFAULT_LABELS
from prise.report.statistics import BOOTSTRAP_REPS
from prise.report.tables import PAPER, report

BLOCK = re.compile(
    r"(?P<open><!-- (?P<kind>prise-report|include): (?P<args>[^\n]*?) -->\n)(?P<body>.*?)"
    r"(?P<close><!-- /(?P=kind) -->)",
    re.S,
)


class DocTableError(ValueError):
    """A block that cannot be generated; the message names the file, its line and why."""


@dataclass(frozen=True)
class StaleBlock:
    """A block whose committed text is not what the archive gives."""

    doc: Path
    line: int
    header: str

    def __str__(self) -> str:
        return f"{self.doc}:{self.line}: the table of <!-- {self.header} --> differs from what results/ gives"


def _report_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="prise-report block", add_help=False, exit_on_error=False)
    parser.add_argument("runs", nargs="+")
    parser.add_argument("--paper", choices=sorted(PAPER))
    parser.add_argument("--reps", type=int, default=BOOTSTRAP_REPS)
    parser.add_argument("--methods", nargs="+")
    parser.add_argument("--seeds", nargs="+", type=int)
    parser.add_argument("--cost", action="store_true")
    parser.add_argument("--pretrain", nargs="+", default=[])
    parser.add_argument("--figures")
    parser.add_argument("--against", nargs="+", default=[])
    parser.add_argument("--labels", nargs=2, default=list(DEFAULT_LABELS))
    return parser


def block_text(
    kind: str, args: str, root: Path, doc: Path | None = None, body: str = "", write: bool = False
) -> str:
    """The generated text of one block (without its markers). A report block with ``--figures``
    links them from ``doc``'s folder and, with ``write``, writes them (refusing to overwrite a file
    that ``body``, the block's text now, does not link)."""
    if kind == "include":
        return (root / args.strip()).read_text().rstrip("\n")
    try:
        parsed = _report_parser().parse_args(shlex.split(args))
    except (argparse.ArgumentError, SystemExit) as err:
        raise ValueError(f"arguments {args!r}: {err}") from None
    figures = None
    if parsed.figures:
        figures = FigureFiles(root / parsed.figures, (doc or root / "doc.md").parent)
        if write:
            figures.check_ours(body)
    return report(
        [root / r for r in parsed.runs],
        paper=parsed.paper,
        reps=parsed.reps,
        methods=parsed.methods,
        seeds=parsed.seeds,
        cost=parsed.cost,
        pretrain=[root / p for p in parsed.pretrain],
        against=[root / a for a in parsed.against],
        against_labels=tuple(parsed.labels),
        figures=figures,
        write_figures=write,
        root=root,
    )


def _figures_missing(body: str, doc: Path) -> bool:
    """A block's linked figures that are not on disk (a fresh clone that lost one, a deleted file)."""
    links = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", body)
    return any(not (doc.parent / link).is_file() for link in links)


def render(text: str, root: Path, doc: Path, check: bool = True) -> tuple[str, list[StaleBlock]]:
    """``text`` with every block regenerated, and the blocks whose text changed or whose figures
    are missing; unless ``check``, the figures of those blocks are written."""
    stale: list[StaleBlock] = []
    out: list[str] = []
    end = 0
    for m in BLOCK.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        try:
            body = block_text(m["kind"], m["args"], root, doc) + "\n"
            changed = body != m["body"] or _figures_missing(body, doc)
            if changed and not check and "--figures" in m["args"]:  # only figures need a second pass
                body = block_text(m["kind"], m["args"], root, doc, m["body"], write=True) + "\n"
        except (OSError, ValueError) as err:
            raise DocTableError(f"{doc}:{line}: <!-- {m['kind']}: {m['args']} -->: {err}") from None
        if changed:
            stale.append(StaleBlock(doc, line, f"{m['kind']}: {m['args']}"))
        out += [text[end : m.start()], m["open"], body, m["close"]]
        end = m.end()
    out.append(text[end:])
    return "".join(out), stale


def update_docs(docs: Iterable[str | Path], root: str | Path, check: bool = False) -> list[StaleBlock]:
    """Regenerate the blocks of each doc from the archive under ``root`` (written atomically unless
    ``check``); returns the blocks that were (or, with ``check``, would be) changed."""
    root = Path(root)
    stale: list[StaleBlock] = []
    for doc in map(Path, docs):
        try:
            text = doc.read_text(encoding="utf-8")
        except OSError as err:
            raise DocTableError(f"{doc}: cannot be read ({err.strerror})") from None
        new, changed = render(text, root, doc, check)
        stale += changed
        if changed and not check:
            write_text_atomic(doc, new)
    return stale
