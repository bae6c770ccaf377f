"""Nothing a user made is lost under races and full disks, through the console tools: two
generators racing for one file, two `prise fit` of one run name, a full disk while `last.ckpt` is
replaced, a truncated `last.ckpt` on resume, and `prise-report` over a user's figure-named file
(docs/RELIABILITY.md)."""

from __future__ import annotations

import errno
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from prise.cli.data import main as prise_data
from prise.cli.main import main as prise_main
from prise.cli.report import main as prise_report
from prise.data.demo_file import read_generation_settings
from prise.data.demo_file_writer import DemoFileWriter
from tests.builders import fit_args
from tests.cli.test_bad_inputs import CONFIGS, TASK, _hashes, _prise
from tests.report.test_report import _results


def test_a_generator_finishing_second_never_replaces_the_first_ones_data(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "d"
    other = [sys.executable, "-m", "prise.cli.data", "metaworld", "--tasks", TASK, "--demos", "1"]
    add = DemoFileWriter.add

    def add_while_another_generator_runs(self: DemoFileWriter, episode) -> None:
        if not self.path.exists():  # the other `prise-data`, started a second later, finishes first
            done = subprocess.run(
                [*other, "--noise", "0.1", "--out", str(out)], capture_output=True, text=True
            )
            assert done.returncode == 0, done.stderr
        add(self, episode)

    monkeypatch.setattr(DemoFileWriter, "add", add_while_another_generator_runs)
    code = prise_data(["metaworld", "--tasks", TASK, "--demos", "1", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 1 and "written by another process while this one generated" in err, err
    assert "noise: file 0.1, asked 0.0" in err and f"{TASK}_demo.hdf5" in err
    recorded = read_generation_settings(out / f"{TASK}_demo.hdf5")
    assert recorded is not None and recorded[1]["noise"] == 0.1  # the finished one's data, whole
    assert not list(out.glob(".*.tmp"))


def _fit_args(data: Path, root: Path, *more: str) -> list[str]:
    one_episode = "--trainer.callbacks.init_args.episodes_per_task=1"  # the config's 40 cost ~20 s a run
    return fit_args(CONFIGS / "bc_state.yaml", data, root, one_episode, *more)


def _one_run(
    data: Path, root: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> Path:
    """The folder of one finished 2-step BC run under ``root`` (its only run)."""
    assert _prise(_fit_args(data, root), monkeypatch, capsys)[0] == 0
    (run,) = [p for p in root.iterdir() if p.is_dir()]
    return run


def _hold_lock(path: Path) -> subprocess.Popen:
    """Another live process holding ``path`` (as a `prise fit` holds its run folder's lock)."""
    code = (
        "import sys; from filelock import FileLock; lock = FileLock(sys.argv[1]); lock.acquire(); "
        "print('held', flush=True); sys.stdin.read()"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", code, str(path)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
    return holder


@pytest.mark.slow
def test_a_live_runs_folder_is_never_shared(
    state_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "runs"
    first = _one_run(state_data, root, monkeypatch, capsys)
    # a second run of that name at its start: its folder holds only config.yaml, as a failed start's
    live = first.with_name(f"{first.name}-1")
    live.mkdir()
    (live / "config.yaml").write_text("# a live run, before its first metrics\n")
    holder = _hold_lock(live / ".run.lock")
    try:
        before = _hashes(live)
        monkeypatch.setattr(sys, "argv", ["prise", *_fit_args(state_data, root)])
        assert prise_main() == 0 and _hashes(live) == before  # not taken over
        second = first.with_name(f"{first.name}-2")
        assert (second / "metrics.csv").is_file()
        warning = f"prise: warning: {first} holds an earlier run; this one writes to {second}"
        assert warning in capsys.readouterr().err
        # resuming the live run is refused, naming it
        (live / "checkpoints").mkdir()
        (live / "checkpoints" / "last.ckpt").write_bytes((first / "checkpoints" / "last.ckpt").read_bytes())
        (first.with_name(f"{first.name}-2") / "checkpoints" / "last.ckpt").unlink()
        code, last = _prise(_fit_args(state_data, root, "--ckpt_path=last"), monkeypatch, capsys)
        assert code == 1 and last.startswith("prise: error: ") and str(live) in last
        assert "another process trains this run now" in last
    finally:
        holder.kill()
        holder.wait()
    # a stub whose lock a dead process left: free, so the next run takes it over
    dead = first.with_name(f"{first.name}-3")
    dead.mkdir()
    (dead / "config.yaml").write_text("# a failed start\n")
    (dead / ".run.lock").write_text("")
    (live / "checkpoints" / "last.ckpt").unlink()
    assert _prise(_fit_args(state_data, root), monkeypatch, capsys)[0] == 0
    assert (dead / "metrics.csv").is_file() and not first.with_name(f"{first.name}-4").exists()


@pytest.mark.slow
def test_a_resume_after_a_failed_start_takes_the_real_run(
    state_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "runs"
    real = _one_run(state_data, root, monkeypatch, capsys)
    stub = real.with_name(f"{real.name}-1")  # what a start that failed before its first step leaves
    stub.mkdir()
    (stub / "config.yaml").write_text("# a failed start\n")
    (stub / "wandb_id").write_text("abc")
    before = _hashes(stub)
    code, line = _prise(
        _fit_args(state_data, root, "--ckpt_path=last", "--trainer.max_steps=4"), monkeypatch, capsys
    )
    assert code == 0, line
    assert _hashes(stub) == before and not (stub / "checkpoints").exists()  # the stub is left alone
    last = torch.load(real / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
    assert last["global_step"] == 4  # the real run went on from step 2, not a new run from scratch


@pytest.mark.slow
def test_a_full_disk_keeps_the_last_checkpoint_and_a_truncated_one_is_named(
    state_data: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "runs"
    run = _one_run(state_data, root, monkeypatch, capsys)
    last = run / "checkpoints" / "last.ckpt"
    good = last.read_bytes()
    save = torch.save

    def save_until_the_disk_is_full(obj, f, *args, **kwargs) -> None:
        if hasattr(f, "write") and getattr(f, "name", "").endswith(".tmp"):
            f.write(b"PK\x03\x04 half a checkpoint")
            raise OSError(errno.ENOSPC, "No space left on device")
        save(obj, f, *args, **kwargs)

    monkeypatch.setattr(torch, "save", save_until_the_disk_is_full)
    code, line = _prise(
        _fit_args(state_data, root, "--ckpt_path=last", "--trainer.max_steps=4"), monkeypatch, capsys
    )
    monkeypatch.setattr(torch, "save", save)
    assert code == 1 and line.startswith("prise: error: ") and f"{last}: could not be written" in line
    assert "No space left on device" in line and "last.ckpt as it was is kept" in line
    assert last.read_bytes() == good and not list(last.parent.glob(".*.tmp"))  # the old one, whole

    results = run / "eval" / "results.json"  # a full disk when the evaluation's results are written
    before = results.read_bytes()
    write_text = Path.write_text

    def write_until_the_disk_is_full(self: Path, text: str, *args, **kwargs) -> int:
        if self.name.startswith(".results.json."):
            write_text(self, "")  # what a full disk leaves: a 0-byte temp file
            raise OSError(errno.ENOSPC, "No space left on device")
        return write_text(self, text, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", write_until_the_disk_is_full)
    code, line = _prise(
        _fit_args(state_data, root, "--ckpt_path=last", "--trainer.max_steps=4"), monkeypatch, capsys
    )
    monkeypatch.setattr(Path, "write_text", write_text)
    assert code == 1 and line == (
        f"prise: error: {results}: could not be written (No space left on device); "
        "results.json as it was is kept"
    )
    assert results.read_bytes() == before and not list(results.parent.glob(".*.tmp"))

    (last.parent / "epoch=0-step=2.ckpt").write_bytes(good)  # a top-k checkpoint, intact
    last.write_bytes(good[: len(good) // 3])  # truncated by something else
    code, line = _prise(_fit_args(state_data, root, "--ckpt_path=last"), monkeypatch, capsys)
    assert code == 1 and line.startswith("prise: error: ") and f"{last}: not a readable checkpoint" in line
    assert "checkpoints beside it: epoch=0-step=2.ckpt" in line  # the intact one, named


def test_a_report_never_replaces_a_users_file_of_a_figures_name(tmp_path: Path) -> None:
    runs, out = tmp_path / "runs", tmp_path / "out" / "report.md"
    _results(runs / "a", "prise", 0, [{"t1-v3": 0.4}], finished=False)  # no statistics: bars only
    assert prise_report([str(runs), "--out", str(out)]) == 0
    mine = out.with_name("report_intervals.png")
    mine.write_bytes(b"the user's own figure")
    _results(runs / "b", "prise", 1, [{"t1-v3": 0.6}])
    _results(runs / "c", "prise", 2, [{"t1-v3": 0.2}])
    (runs / "a").rename(tmp_path / "a_moved")  # now every run is finished: statistics and 3 figures
    before = (out.read_bytes(), mine.read_bytes())
    assert prise_report([str(runs), "--out", str(out), "--reps", "200"]) == 1
    assert (out.read_bytes(), mine.read_bytes()) == before
