"""`PhaseClock`: phases are exclusive (nested time counts once), and marks cut windows whose own
time is what no phase measured."""

from __future__ import annotations

import json

import pytest

from prise.core import phase_clock
from prise.core.phase_clock import PhaseClock


class FakeTime:
    """A perf_counter that moves only when told."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_nested_phases_count_once_and_windows_get_the_rest(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeTime()
    monkeypatch.setattr(phase_clock.time, "perf_counter", fake)
    clock = PhaseClock()
    fake.now += 2.0  # start-up
    clock.mark("fit_setup")
    with clock.measure("eval/other"):
        fake.now += 1.0
        with clock.measure("eval/simulation"):
            fake.now += 3.0
        with clock.measure("eval/policy"):
            fake.now += 0.5
    fake.now += 4.0  # nothing measured: the window's own time
    clock.count("env_steps", 120)
    clock.mark("train_end")
    with pytest.raises(RuntimeError), clock.measure("checkpoints"):  # a phase that raises still counts
        fake.now += 0.25
        raise RuntimeError("disk full")
    assert dict(clock.seconds) == {
        "eval/other": 1.0,
        "eval/simulation": 3.0,
        "eval/policy": 0.5,
        "checkpoints": 0.25,
    }
    assert clock.unmeasured("started", "fit_setup") == 2.0
    assert clock.unmeasured("fit_setup", "train_end") == 4.0
    assert clock.unmeasured("train_end") == 0.0
    assert clock.counts["env_steps"] == 120
    clock.reset()
    assert not clock.seconds and not clock.marks and clock.started == fake.now


def test_a_phase_can_span_two_hooks_and_ends_where_it_began(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeTime()
    monkeypatch.setattr(phase_clock.time, "perf_counter", fake)
    clock = PhaseClock()
    clock.begin("validation")  # on_validation_start
    fake.now += 2.0
    with clock.measure("checkpoints"):
        fake.now += 1.0
    clock.end("validation")  # on_validation_end
    assert dict(clock.seconds) == {"validation": 2.0, "checkpoints": 1.0}
    clock.begin("validation")
    with pytest.raises(RuntimeError, match="'validation' is the innermost open phase"):
        clock.end("eval/other")


def test_a_segment_written_while_training_runs_its_window_to_now(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeTime()
    monkeypatch.setattr(phase_clock.time, "perf_counter", fake)
    clock = PhaseClock()
    fake.now += 2.0
    clock.mark("fit_setup")
    fake.now += 1.0
    clock.mark("train_start")
    fake.now += 5.0  # training, no train_end yet: a checkpoint's write of the segment
    with clock.measure("checkpoints"):
        fake.now += 0.5
    at_checkpoint = phase_clock.segment(clock, train_steps=40, ended="checkpoint")
    assert at_checkpoint["phases"] == {
        "start-up": 2.0,
        "fit start": 1.0,
        "training steps": 5.0,
        "checkpoints": 0.5,
    }
    assert at_checkpoint["wall"] == 8.5 and at_checkpoint["ended"] == "checkpoint"
    fake.now += 3.0
    clock.mark("train_end")
    fake.now += 1.0
    at_end = phase_clock.segment(clock, train_steps=60)
    assert at_end["phases"]["training steps"] == 8.0 and at_end["phases"]["teardown"] == 1.0
    assert at_end["wall"] == 12.5 and at_end["ended"] == "end"


def test_timing_file_sums_the_segments_and_restarts_an_unreadable_file(tmp_path) -> None:
    path = tmp_path / phase_clock.TIMING_FILE
    killed = {
        "wall": 8.0,
        "phases": {"training steps": 8.0},
        "counts": {"train_steps": 40},
        "ended": "checkpoint",
    }
    resumed = {"wall": 4.0, "phases": {"training steps": 3.0, "teardown": 1.0}, "counts": {"train_steps": 20}}
    path.write_text(json.dumps(phase_clock.timing_file([killed])))
    both = phase_clock.add_segment(path, resumed)
    assert both["segments"] == [killed, resumed]
    assert both["total"] == {
        "wall": 12.0,
        "phases": {"training steps": 11.0, "teardown": 1.0},
        "counts": {"train_steps": 60},
    }
    path.write_text("{not json")
    assert phase_clock.read_segments(path) == [] and phase_clock.add_segment(path, resumed)["segments"] == [
        resumed
    ]
