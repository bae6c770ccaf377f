"""One HDF5 file per task in LIBERO's layout: validating it and reading its settings (written by
`prise.data.demo_file_writer`).

Layout (LIBERO's ``scripts/create_dataset.py``; our MetaWorld generator writes the same)::

    data                 attrs: problem_info (JSON, with language_instruction), env_args (JSON),
                                num_demos, total, macros_image_convention
    data/demo_<i>        attrs: num_samples
        actions  (T, A)  float
        dones    (T,)    rewards (T,)
        obs/<key>        images (T, H, W, 3) uint8; low-dim vectors (T, D) float
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from prise.core.benchmark import benchmark_of
from prise.core.image_convention import LIBERO_DEFAULT
from prise.core.suites import DEMO_SUFFIX, task_name_of

REQUIRED_DEMO_KEYS = ("actions", "obs")


class DemoFileError(ValueError):
    """A demo file that does not follow the layout; the message names the file, demo and key."""

    def __init__(self, path: str | Path, problem: str, demo: str | None = None, key: str | None = None):
        where = str(path) + (
            f" [{demo}" + (f"/{key}" if key else "") + "]" if demo else (f" [{key}]" if key else "")
        )
        super().__init__(f"{where}: {problem}")
        self.path, self.demo, self.key, self.problem = str(path), demo, key, problem


def is_image(arr_shape: tuple[int, ...], dtype: np.dtype) -> bool:
    """Images are ``(T, H, W, 3)`` uint8; everything else is low-dim."""
    return dtype == np.uint8 and len(arr_shape) == 4 and arr_shape[-1] == 3


def demo_sort_key(name: str) -> tuple[int, str]:
    """``demo_10`` after ``demo_9``: LIBERO numbers demos without zero padding."""
    m = re.fullmatch(r"demo_(\d+)", name)
    return (int(m.group(1)), name) if m else (1 << 30, name)


def language_from_file_name(path: str | Path) -> str:
    """LIBERO-style file names carry the instruction: ``KITCHEN_SCENE3_turn_on_the_stove_demo.hdf5``."""
    stem = task_name_of(path)
    stem = re.sub(r"^[A-Z0-9_]*SCENE\d+_", "", stem)
    return stem.replace("_", " ").replace("-v3", "").replace("-", " ").strip()


def language_of(path: str | Path, problem_info: Mapping[str, Any]) -> str:
    """The task's instruction: ``problem_info["language_instruction"]``, else from the file name."""
    lang = problem_info.get("language_instruction")
    if isinstance(lang, list):  # some LIBERO exports store it as a list of fragments
        lang = "".join(lang)
    if isinstance(lang, str) and lang.strip().strip('"'):
        return lang.strip().strip('"')
    return language_from_file_name(path)


def read_json_attr(path: str | Path, attrs: h5py.AttributeManager, key: str) -> dict[str, Any]:
    """A JSON attribute of ``data``; missing is empty, malformed is an error naming the key."""
    if key not in attrs:
        return {}
    raw = attrs[key]
    raw = raw.decode() if isinstance(raw, bytes) else str(raw)
    try:
        value = json.loads(raw)
    except json.JSONDecodeError as err:
        raise DemoFileError(path, f"attribute is not valid JSON ({err})", key=f"data.attrs[{key}]") from err
    if not isinstance(value, dict):
        raise DemoFileError(path, "attribute must be a JSON object", key=f"data.attrs[{key}]")
    return value


@dataclass
class ObsSpec:
    """Shape of one step of an observation key (without the time axis) and its dtype."""

    shape: tuple[int, ...]
    dtype: str

    @property
    def is_image(self) -> bool:
        return is_image((0, *self.shape), np.dtype(self.dtype))


@dataclass
class DemoFileSummary:
    """What `prise-data inspect` reports of one valid file."""

    path: str
    task: str
    language: str
    num_demos: int
    total_steps: int
    demo_lengths: list[int]
    obs: dict[str, ObsSpec]
    action_dim: int
    action_min: float
    action_max: float
    image_convention: str
    env_args: dict[str, Any] = field(default_factory=dict)


def check_finite(path: Path, demo: str, key: str, arr: np.ndarray) -> None:
    """Refuse NaN or inf in a float array, naming the file, demo and key."""
    if np.issubdtype(arr.dtype, np.floating) and not np.isfinite(arr).all():
        bad = int((~np.isfinite(arr)).sum())
        raise DemoFileError(path, f"{bad} NaN/inf value(s); expected finite numbers", demo, key)


def check_like_first(path: Path, demo: str, key: str, width: Any, first: Any) -> None:
    """Refuse a demo whose per-step width differs from the file's first demo (batches of the two
    would fail in ``torch.stack`` without naming the file)."""
    if width != first:
        what = "action width" if key == "actions" else "width"
        raise DemoFileError(path, f"{what} {width}; expected {first} like the first demo", demo, key)


def check_named_task(path: str | Path, env_args: Mapping[str, Any]) -> None:
    """Refuse a generated file whose name and contents disagree (``push-v3_demo.hdf5`` holding
    reach demos would train as push and roll out reach). LIBERO's own files name their env type,
    not the task, in ``env_args``: only files whose env_args name the task are checked."""
    recorded = env_args.get("env_name")
    if benchmark_of(env_args) != "metaworld" or not isinstance(recorded, str):
        return
    named = task_name_of(path)
    if recorded != named:
        raise DemoFileError(
            path,
            f"holds {recorded!r} demos but is named for {named!r}; rename it {recorded}{DEMO_SUFFIX} "
            "or generate the task it is named for",
            key="data.attrs[env_args].env_name",
        )


def inspect_demo_file(path: str | Path) -> DemoFileSummary:
    """Validate a demo file fully and summarize it; raises :class:`DemoFileError` on any defect.

    Checks: HDF5 at all, a ``data`` group with demos, ``actions`` and ``obs`` in every demo, equal
    lengths within a demo, equal action and observation widths across demos, no NaN or inf.
    """
    path = Path(path)
    if not path.is_file():
        raise DemoFileError(path, "no such file")
    if not h5py.is_hdf5(path):
        raise DemoFileError(path, "not an HDF5 file")
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise DemoFileError(path, f"cannot be opened as HDF5 ({err})") from err
    with f:
        if "data" not in f or not isinstance(f["data"], h5py.Group):
            raise DemoFileError(
                path, "missing group; expected LIBERO's layout with data/demo_<i>", key="data"
            )
        grp = f["data"]
        problem_info = read_json_attr(path, grp.attrs, "problem_info")
        env_args = read_json_attr(path, grp.attrs, "env_args")
        check_named_task(path, env_args)
        demos = sorted((k for k in grp if isinstance(grp[k], h5py.Group)), key=demo_sort_key)
        if not demos:
            raise DemoFileError(path, "no demos; expected groups data/demo_<i>", key="data")
        obs_specs: dict[str, ObsSpec] | None = None
        action_dim: int | None = None
        lengths: list[int] = []
        a_min, a_max = np.inf, -np.inf
        for demo in demos:
            d = grp[demo]
            for key in REQUIRED_DEMO_KEYS:
                if key not in d:
                    raise DemoFileError(path, "missing key", demo, key)
            actions = d["actions"][()]
            if actions.ndim != 2:
                raise DemoFileError(path, f"shape {actions.shape}; expected (T, action_dim)", demo, "actions")
            n = actions.shape[0]
            if n == 0:
                raise DemoFileError(path, "0 steps; expected at least one", demo, "actions")
            action_dim = actions.shape[1] if action_dim is None else action_dim
            check_like_first(path, demo, "actions", actions.shape[1], action_dim)
            check_finite(path, demo, "actions", actions)
            for key in ("rewards", "dones"):
                if key in d and d[key].shape[0] != n:
                    raise DemoFileError(
                        path, f"length {d[key].shape[0]}; expected {n} like actions", demo, key
                    )
            if "num_samples" in d.attrs and int(d.attrs["num_samples"]) != n:
                raise DemoFileError(
                    path,
                    f"num_samples says {int(d.attrs['num_samples'])}; actions have {n} steps",
                    demo,
                    "num_samples",
                )
            specs: dict[str, ObsSpec] = {}
            for key, ds in d["obs"].items():
                if ds.shape[0] != n:
                    raise DemoFileError(
                        path, f"length {ds.shape[0]}; expected {n} like actions", demo, f"obs/{key}"
                    )
                specs[key] = ObsSpec(tuple(int(s) for s in ds.shape[1:]), str(ds.dtype))
                if not specs[key].is_image:
                    check_finite(path, demo, f"obs/{key}", ds[()])
            if obs_specs is None:
                obs_specs = specs
            else:
                for key, spec in obs_specs.items():
                    if key not in specs:
                        raise DemoFileError(
                            path, "missing key (present in the first demo)", demo, f"obs/{key}"
                        )
                    check_like_first(path, demo, f"obs/{key}", specs[key].shape, spec.shape)
                extra = sorted(set(specs) - set(obs_specs))
                if extra:
                    raise DemoFileError(path, "key absent from the first demo", demo, f"obs/{extra[0]}")
            lengths.append(n)
            if n:
                a_min, a_max = min(a_min, float(actions.min())), max(a_max, float(actions.max()))
        convention = grp.attrs.get("macros_image_convention", LIBERO_DEFAULT)
        convention = convention.decode() if isinstance(convention, bytes) else str(convention)
        return DemoFileSummary(
            path=str(path),
            task=str(problem_info.get("task", task_name_of(path))),
            language=language_of(path, problem_info),
            num_demos=len(demos),
            total_steps=int(sum(lengths)),
            demo_lengths=lengths,
            obs=obs_specs or {},
            action_dim=int(action_dim or 0),
            action_min=float(a_min),
            action_max=float(a_max),
            image_convention=convention,
            env_args=env_args,
        )


def read_generation_settings(path: str | Path) -> tuple[int, dict[str, Any]] | None:
    """``(num_demos, env_args["generation"])`` of a generated file, or ``None`` if it is missing or
    unreadable (the generator then writes it anew)."""
    if not Path(path).exists():
        return None
    try:
        with h5py.File(path, "r") as f:
            args = json.loads(f["data"].attrs["env_args"])
            return int(f["data"].attrs["num_demos"]), dict(args.get("generation", {}))
    except (OSError, KeyError, ValueError):
        return None


def read_instruction(path: str | Path) -> str:
    """A demo file's language instruction (``problem_info``), without reading its demos."""
    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise DemoFileError(path, f"cannot be opened as HDF5 ({err})") from err
    with f:
        if "data" not in f:
            raise DemoFileError(path, "missing group; expected LIBERO's layout", key="data")
        return language_of(path, read_json_attr(path, f["data"].attrs, "problem_info"))


def content_sha256(path: str | Path) -> str:
    """``sha256:<hex>`` of what a demo file holds, not how HDF5 laid it out: every dataset (name,
    dtype, shape, values) and every attribute, in name order. Two files of the same demos
    written by other h5py or HDF5 versions, or chunked otherwise, hash the same here even where
    their bytes differ (`prise.core.file_hash` is of the bytes)."""
    digest = hashlib.sha256()

    def add_attrs(name: str, obj: h5py.HLObject) -> None:
        for key in sorted(obj.attrs):
            value = obj.attrs[key]
            digest.update(f"{name}@{key}={value.decode() if isinstance(value, bytes) else value!r}".encode())

    def visit(name: str, obj: h5py.HLObject) -> None:
        add_attrs(name, obj)
        if isinstance(obj, h5py.Dataset):
            arr = np.ascontiguousarray(obj[()])
            digest.update(f"{name}:{arr.dtype.str}:{arr.shape}".encode())
            digest.update(arr.tobytes())

    try:
        f = h5py.File(path, "r")
    except OSError as err:
        raise DemoFileError(path, f"cannot be opened as HDF5 ({err})") from err
    with f:
        add_attrs("", f)
        names: list[str] = []
        f.visit(names.append)  # visits in name order within each group
        for name in sorted(names):
            visit(name, f[name])
    return "sha256:" + digest.hexdigest()
