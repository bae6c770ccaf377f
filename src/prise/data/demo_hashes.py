"""Are two machines' demos the same? Each demo file's hashes, recorded and compared.

`prise-data hashes DIR` prints ``{file name: {"bytes": ..., "content": ...}}``; with
``--against RECORD`` it compares with an earlier output or with a results.json, whose provenance
holds the byte hashes of the demos the run trained on. Files are matched by name: demos
regenerated on another machine have the same names, so a differing hash says the generator's
output differs there (the simulator's floating point, a package version), not where it was put.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from prise.core.file_hash import file_hash
from prise.data.demo_file import content_sha256

Hashes = dict[str, dict[str, str]]


def demo_hashes(files: Sequence[Path]) -> Hashes:
    """``{file name: {"bytes": sha256 of the bytes, "content": sha256 of what it holds}}``."""
    return {f.name: {"bytes": file_hash(f), "content": content_sha256(f)} for f in files}


def read_hash_record(path: Path) -> Hashes:
    """A record to compare with: `demo_hashes`' JSON, or a results.json's ``provenance.data``
    (byte hashes only)."""
    try:
        raw = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise ValueError(f"{path}: cannot be read as JSON ({err})") from err
    if isinstance(raw, dict) and isinstance(raw.get("provenance"), dict):
        data = raw["provenance"].get("data")
        if not isinstance(data, dict):
            raise ValueError(f"{path}: provenance has no demo hashes (key provenance.data)")
        return {Path(name).name: {"bytes": str(h)} for name, h in data.items()}
    if not isinstance(raw, dict) or not all(isinstance(v, dict) for v in raw.values()):
        raise ValueError(
            f"{path}: expected `prise-data hashes` output ({{file: {{bytes, content}}}}) or a results.json"
        )
    return {name: {k: str(v) for k, v in h.items()} for name, h in raw.items()}


def compare_hashes(got: Hashes, record: Hashes) -> tuple[list[str], int]:
    """One line per file in both (``same`` or what differs) and per file in one only; and how
    many of the common files differ in a hash both name."""
    lines, differing = [], 0
    for name in sorted(set(got) | set(record)):
        if name not in record:
            lines.append(f"{name}: not in the record")
            continue
        if name not in got:
            lines.append(f"{name}: in the record, not here")
            continue
        kinds = [k for k in ("bytes", "content") if k in record[name]]
        differs = [k for k in kinds if got[name][k] != record[name][k]]
        differing += bool(differs)
        lines.append(
            f"{name}: " + (f"differs ({', '.join(differs)})" if differs else f"same ({', '.join(kinds)})")
        )
    return lines, differing
