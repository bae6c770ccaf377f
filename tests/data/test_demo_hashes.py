"""`prise-data hashes`: the same generation gives the same hashes, a file re-laid-out keeps its
content hash, and a changed value is found, by name, against a record or a results.json."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import pytest

from prise.cli.data import main
from prise.data.demo_hashes import demo_hashes
from tests.conftest import STATE_TASKS


def _relaid(src: Path, dst: Path) -> None:
    """The same groups, datasets and attributes, written compressed (other bytes, same content)."""
    with h5py.File(src, "r") as a, h5py.File(dst, "w") as b:
        for key, value in a.attrs.items():
            b.attrs[key] = value

        def copy(name: str, obj: h5py.HLObject) -> None:
            if isinstance(obj, h5py.Dataset):
                b.create_dataset(name, data=obj[()], compression="gzip")
            else:
                b.require_group(name)
            for key, value in obj.attrs.items():
                b[name].attrs[key] = value

        a.visititems(copy)


def test_a_second_generation_hashes_the_same(state_data: Path, tmp_path: Path) -> None:
    from prise.sources.metaworld import GenerationConfig, generate

    generate(STATE_TASKS, tmp_path, GenerationConfig(demos=3, obs="state", seed=0))
    first = demo_hashes(sorted(state_data.glob("*.hdf5")))
    again = demo_hashes(sorted(tmp_path.glob("*.hdf5")))
    assert len(first) == len(STATE_TASKS) and first == again  # bytes and content, on one machine


def test_content_survives_another_layout_and_a_changed_value_is_found(
    state_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    name = f"{STATE_TASKS[0]}_demo.hdf5"
    record = tmp_path / "record.json"
    assert main(["hashes", str(state_data / name)]) == 0
    record.write_text(capsys.readouterr().out)
    here = tmp_path / "here"
    here.mkdir()
    _relaid(state_data / name, here / name)
    assert main(["hashes", str(here), "--against", str(record)]) == 1
    assert f"{name}: differs (bytes)" in capsys.readouterr().out  # the content hash still agrees
    with h5py.File(here / name, "r+") as f:
        f["data/demo_1/actions"][3, 0] += 1e-6
    assert main(["hashes", str(here), "--against", str(record)]) == 1
    out, err = capsys.readouterr()
    assert f"{name}: differs (bytes, content)" in out and "1 of 1 file(s) differ" in err


def test_a_results_json_is_a_record_of_byte_hashes(
    state_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    got = demo_hashes(sorted(state_data.glob("*.hdf5")))
    results = tmp_path / "results.json"
    data = {f"data/{n}": h["bytes"] for n, h in got.items()}
    results.write_text(json.dumps({"provenance": {"data": data}}))
    assert main(["hashes", str(state_data), "--against", str(results)]) == 0
    assert capsys.readouterr().out.count("same (bytes)") == len(got)
    results.write_text(json.dumps({"provenance": {"code": {}}}))
    assert main(["hashes", str(state_data), "--against", str(results)]) == 1
    assert "provenance has no demo hashes" in capsys.readouterr().err
