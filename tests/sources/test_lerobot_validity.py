"""Our exports read as valid LeRobotDatasets by a reader we did not write: lerobot-doctor (the
checker of LeRobot's dataset visualizer; the `lerobot` package itself pins an older torch)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from prise.sources.lerobot.conversion import export_folder

# The checks of the format itself; the others judge the demos (short episodes, MetaWorld's constant
# state dimensions) and warn about scripted data by design.
FORMAT_CHECKS = {
    "Metadata & Format Compliance",
    "Temporal Consistency",
    "Video Integrity",
    "Feature Consistency",
}


def _doctor(root: Path) -> dict:
    done = subprocess.run(
        [sys.executable, "-m", "lerobot_doctor.cli", str(root), "--json"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout)


def test_an_export_passes_an_independent_format_check(
    state_data: Path, pixel_data: Path, tmp_path: Path
) -> None:
    for source in (state_data, pixel_data):
        exported = tmp_path / source.name
        summary = export_folder(source, exported, episodes_per_file=2)
        report = _doctor(exported)
        assert report["format_version"] == "v3" and report["total_episodes"] == summary.episodes
        assert report["total_frames"] == summary.frames
        checks = {c["name"]: c for c in report["checks"]}
        assert checks.keys() >= FORMAT_CHECKS
        for name in FORMAT_CHECKS:
            assert checks[name]["severity"] == "PASS", checks[name]
        failed = [m for c in report["checks"] for m in c["messages"] if m["severity"] == "FAIL"]
        assert failed == []
    videos = checks["Video Integrity"]["messages"]  # the pixel set's camera was found and decoded
    assert any("corner_rgb: All video files present" in m["message"] for m in videos)
