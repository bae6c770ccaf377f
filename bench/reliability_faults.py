"""The probe's fault cases (bench/reliability_probe.py): races, full disks, kills and resumes need a
process killed or a write failed at a chosen moment, so each is a test through the console tools
(tests/), run here and counted with the probe's cases. A passing test is the verdict it asserts:
``clear`` where the right answer is to refuse naming the culprit, ``fine`` where it is to carry on
correctly (resume, replay, keep the old file); a failing one is ``test failed``."""

from __future__ import annotations

import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# (the case, the test that shows it, the verdict the test asserts when it passes)
FAULTS: list[tuple[str, str, str]] = [
    ("race: two generators on one file, other settings",
     "tests/cli/test_data_loss.py::test_a_generator_finishing_second_never_replaces_the_first_ones_data",
     "clear"),
    ("race: two `prise fit` of one run name",
     "tests/cli/test_data_loss.py::test_a_live_runs_folder_is_never_shared", "clear"),
    ("race: two `prise-study` on one root",
     "tests/study/test_study.py::test_two_studies_never_train_the_same_run", "clear"),
    ("disk full while last.ckpt or results.json is replaced; a truncated last.ckpt on resume",
     "tests/cli/test_data_loss.py::test_a_full_disk_keeps_the_last_checkpoint_and_a_truncated_one_is_named",
     "clear"),
    ("report: --out again over a user's figure-named file",
     "tests/cli/test_data_loss.py::test_a_report_never_replaces_a_users_file_of_a_figures_name", "clear"),
    ("resume: --ckpt_path last after a failed start left a stub",
     "tests/cli/test_data_loss.py::test_a_resume_after_a_failed_start_takes_the_real_run", "fine"),
    ("resume: a killed pretraining",
     "tests/training/test_resume.py::test_killed_pretraining_resumes_where_it_stopped", "fine"),
    ("resume: metrics of a resumed run, one row per step",
     "tests/training/test_tracking.py::test_a_resumed_runs_metrics_have_one_row_per_step_and_lose_none",
     "fine"),
    ("resume: a study killed mid-run",
     "tests/study/test_study.py::test_a_killed_study_resumes_only_what_is_unfinished", "fine"),
    ("kill: an env worker mid-evaluation",
     "tests/envs/test_episode_runner.py::"
     "test_a_worker_killed_mid_evaluation_is_restarted_and_its_episodes_replayed", "fine"),
    ("kill: an interrupted generator",
     "tests/sources/test_metaworld_generator.py::test_interrupted_generation_leaves_no_file", "fine"),
    ("data: finite demos that drive the loss to NaN",
     "tests/cli/test_bad_inputs.py::test_non_finite_loss_stops_before_any_checkpoint_or_vocabulary",
     "clear"),
]  # fmt: skip


def run_faults() -> list[dict]:
    """Run the fault tests in one pytest session; a row per case, as the probe's rows."""
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "junit.xml"
        done = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
             f"--junitxml={report}", *(test for _, test, _ in FAULTS)],
            cwd=ROOT, capture_output=True, text=True,
        )  # fmt: skip
        if not report.is_file():
            raise RuntimeError(f"the fault tests did not run:\n{done.stdout[-2000:]}{done.stderr[-2000:]}")
        outcome: dict[str, tuple[bool, float]] = {}
        for case in ET.parse(report).getroot().iter("testcase"):
            name = case.get("name", "").split("[")[0]
            failed = any(child.tag in {"failure", "error", "skipped"} for child in case)
            outcome[name] = (not failed, float(case.get("time", 0)))
    rows = []
    for name, test, verdict in FAULTS:
        passed, seconds = outcome.get(test.rsplit("::", 1)[1], (False, 0.0))
        rows.append(
            {"case": name, "verdict": verdict if passed else "test failed", "test": test,
             "seconds": round(seconds, 1)}
        )  # fmt: skip
    return rows
