"""The docs' tables are generated from the archive: a block is filled from results/, a hand-edited
number is caught naming the doc and line, and the repository's own docs are up to date."""

from __future__ import annotations

from pathlib import Path

import pytest

from prise.cli.report import main
from prise.eval.results import Evaluation, ResultsFile, TaskResult
from prise.report.doc_tables import DocTableError, update_docs

ROOT = Path(__file__).parents[2]
DOCS = [*sorted((ROOT / "docs").glob("*.md")), ROOT / "README.md"]  # every page: one may hold a block


def _run(folder: Path, seed: int, rates: list[float]) -> None:
    evaluations = [
        Evaluation(i, 10 * (i + 1), {"t1-v3": TaskResult(r, 10, round(10 * r), 50.0)})
        for i, r in enumerate(rates)
    ]
    ResultsFile("prise", seed, 10, 1000, True, evaluations).write(folder / "eval" / "results.json")


def test_a_block_is_filled_from_the_archive_and_a_hand_edit_is_named(tmp_path: Path) -> None:
    _run(tmp_path / "results" / "a", 0, [0.3, 0.5])
    (tmp_path / "results" / "table.md").write_text("| archived | table |\n")
    doc = tmp_path / "doc.md"
    doc.write_text(
        "# Results\n\n<!-- prise-report: results --reps 200 -->\nold\n<!-- /prise-report -->\n\n"
        "<!-- include: results/table.md -->\n<!-- /include -->\nend\n"
    )
    assert [b.line for b in update_docs([doc], tmp_path, check=True)] == [3, 7]
    assert doc.read_text().count("old") == 1  # --check changes nothing
    update_docs([doc], tmp_path)
    text = doc.read_text()
    assert "**50.0 / 50.0**" in text and "| archived | table |\n<!-- /include -->\nend\n" in text
    assert update_docs([doc], tmp_path, check=True) == []
    doc.write_text(text.replace("**50.0 / 50.0**", "**55.0 / 50.0**"))  # a number typed by hand
    (stale,) = update_docs([doc], tmp_path, check=True)
    assert (
        str(stale)
        == f"{doc}:3: the table of <!-- prise-report: results --reps 200 --> differs from what results/ gives"
    )


def test_a_block_reads_only_the_seeds_it_names(tmp_path: Path) -> None:
    _run(tmp_path / "results" / "a", 0, [0.3])
    _run(tmp_path / "results" / "b", 1, [0.7])
    doc = tmp_path / "doc.md"
    doc.write_text("<!-- prise-report: results --reps 200 --seeds 1 -->\n<!-- /prise-report -->\n")
    update_docs([doc], tmp_path)
    text = doc.read_text()
    assert "**70.0 / 70.0**" in text and "1 runs (seed 1);" in text


def test_a_block_without_its_files_names_the_doc_and_line(tmp_path: Path) -> None:
    doc = tmp_path / "doc.md"
    doc.write_text("intro\n<!-- include: results/gone.md -->\n<!-- /include -->\n")
    with pytest.raises(DocTableError, match=r"doc.md:2: <!-- include: results/gone.md -->: .*No such file"):
        update_docs([doc], tmp_path)
    doc.write_text("<!-- prise-report: results --paper nowhere -->\n<!-- /prise-report -->\n")
    with pytest.raises(DocTableError, match=r"doc.md:1: .*invalid choice: 'nowhere'"):
        update_docs([doc], tmp_path)


def test_the_repositorys_docs_are_what_results_gives(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    assert update_docs(DOCS, ROOT, check=True) == []
    assert main(["--docs", *map(str, DOCS), "--check"]) == 0


def test_a_figure_block_writes_its_figures_links_them_and_refuses_someone_elses(tmp_path: Path) -> None:
    for seed, rates in enumerate(([0.3, 0.5], [0.4, 0.6], [0.5, 0.4])):
        _run(tmp_path / "results" / f"s{seed}", seed, rates)
    doc = tmp_path / "docs" / "page.md"
    doc.parent.mkdir()
    block = "<!-- prise-report: results --reps 200 --figures docs/figures/page -->\n<!-- /prise-report -->\n"
    doc.write_text(block)
    assert update_docs([doc], tmp_path, check=True) and not (tmp_path / "docs" / "figures").exists()
    update_docs([doc], tmp_path)
    text = doc.read_text()
    for name in ("page", "page_intervals", "page_tasks"):  # linked from the doc's folder
        assert f"![{name}](figures/{name}.png)" in text
        assert (tmp_path / "docs" / "figures" / f"{name}.png").read_bytes()[:4] == b"\x89PNG"
    assert update_docs([doc], tmp_path, check=True) == []
    (tmp_path / "docs" / "figures" / "page_tasks.png").unlink()  # a figure lost: the block is stale
    assert [b.line for b in update_docs([doc], tmp_path, check=True)] == [1]
    update_docs([doc], tmp_path)
    assert (tmp_path / "docs" / "figures" / "page_tasks.png").is_file() and doc.read_text() == text
    other = tmp_path / "docs" / "other.md"  # a second page whose figures would overwrite a user's file
    (tmp_path / "docs" / "mine_intervals.png").write_bytes(b"mine")
    other.write_text(block.replace("figures/page", "mine"))
    with pytest.raises(DocTableError, match=r"other.md:1: .*mine_intervals.png, which no report links"):
        update_docs([other], tmp_path)
    assert (tmp_path / "docs" / "mine_intervals.png").read_bytes() == b"mine"


def test_the_main_studys_table_names_its_methods() -> None:
    # issue 33's runs are archived in the same results/cpu/fewshot: a block without --methods
    # would take them into the method table of the paper's comparison
    from prise.experiments.methods import FEWSHOT_TABLE

    line = next(
        line
        for line in (ROOT / "docs" / "results.md").read_text().splitlines()
        if line.startswith("<!-- prise-report: results/cpu/fewshot ")
    )
    args = line.removeprefix("<!-- prise-report:").removesuffix("-->").split()
    start = args.index("--methods") + 1
    end = next((i for i in range(start, len(args)) if args[i].startswith("--")), len(args))
    assert tuple(args[start:end]) == FEWSHOT_TABLE
