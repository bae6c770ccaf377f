"""`PhaseClock`: phases are exclusive (nested time counts once), and marks cut windows whose own
time is what no phase measured."""

from __future__ import annotations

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
