"""The layering of docs/ARCHITECTURE.md, checked on the source: nn/ imports only torch, data/ and
envs/ never import each other, only data/'s readers open HDF5, nn/ runs no DDP collectives."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

SRC = Path(__file__).parents[1] / "src" / "prise"
STDLIB = set(sys.stdlib_module_names)


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _files(folder: str) -> list[Path]:
    return sorted((SRC / folder).glob("*.py"))


def test_nn_imports_only_torch() -> None:
    for path in _files("nn"):
        for name in _imports(path):
            top = name.split(".")[0]
            assert top in STDLIB or top == "torch" or name.startswith("prise.nn"), (
                f"{path.name} imports {name}"
            )
        assert "torch.distributed" not in _imports(path), f"{path.name}: DDP belongs in lit/ or callbacks/"


def test_data_and_envs_never_import_each_other() -> None:
    for folder, other in (("data", "prise.envs"), ("envs", "prise.data")):
        for path in _files(folder):
            assert not any(n.startswith(other) for n in _imports(path)), (
                f"{folder}/{path.name} imports {other}"
            )


def test_core_imports_nothing_of_the_framework() -> None:
    for path in _files("core"):
        assert all(not n.startswith("prise.") or n.startswith("prise.core") for n in _imports(path)), (
            path.name
        )


def test_only_the_demo_readers_open_hdf5() -> None:
    users = {p.relative_to(SRC).as_posix() for p in SRC.rglob("*.py") if "h5py" in _imports(p)}
    assert users == {"data/demo_file.py", "data/demo_reader.py"}
