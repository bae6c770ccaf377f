"""The layering of docs/ARCHITECTURE.md, checked on the source: torch modules import only torch,
data/ and envs/ never import each other, experiments/ imports no report, only data/'s readers open
HDF5, torch modules run no DDP collectives, nothing lives at the package root, and no module
imports itself back (no circle)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

SRC = Path(__file__).parents[1] / "src" / "prise"
STDLIB = set(sys.stdlib_module_names)
# Torch modules outside nn/: PRISE's representation parts and the per-policy networks.
TORCH_MODULES = [
    *sorted((SRC / "nn").glob("*.py")),
    *(
        SRC / "actions" / "prise" / f"{name}.py"
        for name in ("network", "quantizer", "action_encoder", "decoders", "latent_dynamics", "code_collapse")
    ),
    *sorted((SRC / "policies").glob("*/network.py")),
    SRC / "policies" / "prise" / "token_decoder_loss.py",
]


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports, at its top or inside a function (``from a import b``: a and a.b)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names |= {node.module, *(f"{node.module}.{a.name}" for a in node.names)}
    return names


def _files(folder: str) -> list[Path]:
    return sorted((SRC / folder).rglob("*.py"))


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def test_torch_modules_import_only_torch() -> None:
    for path in TORCH_MODULES:
        assert path.is_file(), f"{path} is listed as a torch module but does not exist"
        for name in _imports(path):
            top = name.split(".")[0]
            torch_only = (
                top in STDLIB or top == "torch" or name.startswith(("prise.nn", "prise.actions.prise"))
            )
            assert torch_only, f"{path.relative_to(SRC)} imports {name}"
            assert not name.startswith("lightning"), f"{path.relative_to(SRC)} imports {name}"
        assert "torch.distributed" not in _imports(path), (
            f"{path.name}: DDP belongs in LightningModules or callbacks"
        )


def test_data_and_envs_never_import_each_other() -> None:
    for folder, other in (("data", "prise.envs"), ("envs", "prise.data")):
        for path in _files(folder):
            assert not any(n.startswith(other) for n in _imports(path)), (
                f"{folder}/{path.name} imports {other}"
            )


def test_data_imports_no_converter() -> None:
    """Other layouts reach the datamodule through the entry points of data/folder_formats.py."""
    for path in _files("data"):
        assert not any(n.startswith("prise.sources") for n in _imports(path)), path.name


def test_core_imports_nothing_of_the_framework() -> None:
    for path in _files("core"):
        assert all(not n.startswith("prise.") or n.startswith("prise.core") for n in _imports(path)), (
            path.name
        )


def test_the_studies_as_data_import_no_report() -> None:
    """experiments/ holds the studies as data: every study job imports it, and the report's
    statistics would bring scipy.stats (about a second) into each job's start."""
    for path in _files("experiments"):
        assert not any(n.startswith("prise.report") for n in _imports(path)), path.name


def test_only_the_demo_file_modules_open_hdf5() -> None:
    users = {p.relative_to(SRC).as_posix() for p in SRC.rglob("*.py") if "h5py" in _imports(p)}
    assert users == {"data/demo_file.py", "data/demo_file_writer.py", "data/demo_reader.py"}


def test_no_module_at_the_package_root() -> None:
    assert [p.name for p in SRC.glob("*.py")] == ["__init__.py"]


def test_no_import_circle() -> None:
    """No module reaches itself through the modules it imports (lazy imports in functions count)."""
    modules = {_module_name(p): p for p in SRC.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        deps = set()
        for imported in _imports(path):
            while imported and imported not in modules:  # `from a.b import f` -> a.b
                imported = imported.rpartition(".")[0]
            if imported and imported not in (name, "prise"):
                deps.add(imported)
        graph[name] = deps

    def reaches(start: str) -> set[str]:
        seen, todo = set(), list(graph[start])
        while todo:
            m = todo.pop()
            if m not in seen:
                seen.add(m)
                todo += graph[m]
        return seen

    circles = sorted(m for m in graph if m in reaches(m))
    assert circles == [], f"modules on an import circle: {circles}"
