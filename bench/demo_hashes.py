"""Are the study's demos reproducible? Regenerate some of them and compare content hashes with the
archive's record (``results/cpu/demo_hashes.json``), under variants of how the numerics run.

On another machine, this is the cross-machine check issue 32 asks for. On the archive's own
machine it checks two weaker things: that generation is deterministic here (``default``), and
that the demos do not depend on the SIMD code paths numpy and OpenBLAS pick by CPU (``no_avx2``:
numpy's AVX2 dispatch disabled, ``NPY_DISABLE_CPU_FEATURES=X86_V3``, and OpenBLAS forced to its
Nehalem kernels, ``OPENBLAS_CORETYPE=Nehalem``), as on a CPU without AVX2. MuJoCo's own compiled
code is not varied by either: only another machine tests it. Prints JSON; with ``--out`` also
writes it there.

    python bench/demo_hashes.py --tasks box-close-v3 stick-pull-v3 --demos 25
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from prise.core.atomic_write import write_text_atomic
from prise.eval.provenance import code_version, cpu_id, cpu_model, package_versions

REPO = Path(__file__).parents[1]
VARIANTS: dict[str, dict[str, str]] = {
    "default": {},
    "no_avx2": {"NPY_DISABLE_CPU_FEATURES": "X86_V3", "OPENBLAS_CORETYPE": "Nehalem"},
}


def _bin(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


def regenerate(variant: str, tasks: list[str], demos: int, record: Path, work: Path) -> dict:
    """Generate ``tasks`` under ``variant``'s environment and compare with ``record``."""
    env = {**os.environ, **VARIANTS[variant]}
    out = work / variant
    args = ["metaworld", "--tasks", *tasks, "--demos", str(demos), "--obs", "state", "--out", str(out)]
    start = time.perf_counter()
    subprocess.run([_bin("prise-data"), *args], env=env, check=True, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    runtime = subprocess.run(
        [sys.executable, "-c", "import numpy; numpy.show_runtime()"], env=env, capture_output=True, text=True
    ).stdout
    compared = subprocess.run(
        [_bin("prise-data"), "hashes", str(out), "--against", str(record)],
        env=env,
        capture_output=True,
        text=True,
    )
    lines = [line for line in compared.stdout.splitlines() if "in the record, not here" not in line]
    return {
        "env": VARIANTS[variant],
        "generate_s": round(seconds, 1),
        "numpy_runtime": " ".join(runtime.split())[:600],
        "compared": lines,
        "all_same": compared.returncode == 0 and all("same (bytes, content)" in line for line in lines),
    }


def compare(folders: list[Path], record: Path) -> dict:
    """Compare folders generated beforehand with ``record`` (every file they hold)."""
    lines: list[str] = []
    ok = True
    for folder in folders:
        out = subprocess.run(
            [_bin("prise-data"), "hashes", str(folder), "--against", str(record)],
            capture_output=True,
            text=True,
        )
        ok = ok and out.returncode == 0
        lines += [
            f"{folder.name}/{line}"
            for line in out.stdout.splitlines()
            if "in the record, not here" not in line
        ]
    same = sum("same (bytes, content)" in line for line in lines)
    return {
        "folders": [str(f) for f in folders],
        "compared": lines,
        "files": len(lines),
        "same": same,
        "all_same": ok and same == len(lines) > 0,
    }


def this_machine() -> dict:
    """What tells this machine from the record's: CPU, boot id and boot time, packages."""
    info = {
        "cpu": cpu_model(),
        "arch": platform.machine(),
        "cores": os.cpu_count(),
        "hostname": platform.node(),
    }
    boot_id = Path("/proc/sys/kernel/random/boot_id")
    if boot_id.exists():
        info["boot_id"] = boot_id.read_text().strip()
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        info["booted_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(time.time() - uptime))
    info["cpu_id"] = cpu_id()
    info["packages"] = package_versions()
    return info


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", nargs="+", default=["box-close-v3", "stick-pull-v3"])
    parser.add_argument("--demos", type=int, default=25, help="demos per task, as the record's files hold")
    parser.add_argument("--record", type=Path, default=REPO / "results" / "cpu" / "demo_hashes.json")
    parser.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=list(VARIANTS))
    parser.add_argument("--out", type=Path)
    parser.add_argument(
        "--compare", type=Path, nargs="+", help="folders generated beforehand: compare them, generate nothing"
    )
    args = parser.parse_args()
    if args.out is not None and args.out.exists():
        parser.error(f"--out {args.out}: exists; refusing to overwrite it (choose another path)")
    for folder in args.compare or []:
        if not folder.is_dir():
            parser.error(f"--compare {folder}: not a folder of demo files")
    report: dict = {}
    if args.compare:
        report["given"] = compare(args.compare, args.record)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            report["variants"] = {
                v: regenerate(v, args.tasks, args.demos, args.record, Path(tmp)) for v in args.variants
            }
    report = {
        "record": str(args.record.relative_to(REPO))
        if args.record.is_relative_to(REPO)
        else str(args.record),
        "tasks": args.tasks,
        "demos": args.demos,
        "code": code_version(),
        "machine": this_machine(),
        **report,
    }
    if args.compare:
        del report["tasks"], report["demos"]
    text = json.dumps(report, indent=1)
    print(text)
    if args.out:
        write_text_atomic(args.out, text + "\n")  # creates its folder; temp file, then rename


if __name__ == "__main__":
    main()
