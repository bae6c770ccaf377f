"""Reading a LIBERO-layout demo file: chosen and renamed observation keys, upright images, caching.

Low-dim arrays (actions, proprio, state) are read once into memory; images are read on demand
(or cached with ``cache_images=True``). The h5py handle is opened lazily in each process, so a
reader can be handed to DataLoader workers (fork or spawn) safely.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from prise.core.derived_obs import DERIVED_KEYS, stored_key
from prise.core.image_convention import LIBERO_DEFAULT, to_upright, upright_view
from prise.core.obs_keys import ObsKeys, normalize_obs_keys
from prise.core.seeding import task_rng
from prise.core.suites import task_name_of
from prise.data.demo_file import (
    DemoFileError,
    check_finite,
    check_like_first,
    check_named_task,
    demo_sort_key,
    is_image,
    language_of,
    read_json_attr,
)
from prise.data.mapped_frames import MappedFrames, copy_steps

DEMO_STREAM = 7  # the `task_rng` stream of which demos a seed keeps (not the split's, not rollouts')


class DemoReader:
    """One task's demonstrations, read through the observation keys the model asks for.

    Args:
        path: a ``{task}_demo.hdf5`` file in LIBERO's layout.
        obs_keys: model key -> file key under ``obs/`` (or a list of low-dim file keys, concatenated
            in order, e.g. LIBERO's 9-d proprio ``[gripper_states, joint_states]``), or a key
            computed from one (`prise.core.derived_obs`, e.g. ``state_goal_hidden``). ``None`` keeps
            every key of the file under its own name.
        max_demos: read only ``max_demos`` demos; ``None`` reads all.
        cache_images: keep decoded images in memory too (fast, but pixel datasets can be large).
        demo_seed: which ``max_demos`` demos: ``None``, the first ones (in ``demo_<i>`` order); an
            integer, as many drawn at random from the file's demos under this seed and the task's
            name (kept in file order), so each training seed few-shots on its own demos as the
            authors' runs do.
    """

    def __init__(
        self,
        path: str | Path,
        obs_keys: ObsKeys | None = None,
        max_demos: int | None = None,
        cache_images: bool = False,
        demo_seed: int | None = None,
    ) -> None:
        self.path = Path(path)
        self.task = task_name_of(self.path)
        self.cache_images = cache_images
        self._file: h5py.File | None = None
        self._pid: int | None = None
        self._mapped = MappedFrames(self.path)
        try:
            f = h5py.File(self.path, "r")
        except OSError as err:
            raise DemoFileError(self.path, f"cannot be opened as HDF5 ({err})") from err
        with f:
            if "data" not in f:
                raise DemoFileError(self.path, "missing group; expected LIBERO's layout", key="data")
            grp = f["data"]
            self.problem_info: dict[str, Any] = read_json_attr(self.path, grp.attrs, "problem_info")
            self.env_args: dict[str, Any] = read_json_attr(self.path, grp.attrs, "env_args")
            check_named_task(self.path, self.env_args)
            self.language: str = language_of(self.path, self.problem_info)
            conv = grp.attrs.get("macros_image_convention", LIBERO_DEFAULT)
            self.image_convention: str = conv.decode() if isinstance(conv, bytes) else str(conv)
            demos = sorted((k for k in grp if isinstance(grp[k], h5py.Group)), key=demo_sort_key)
            if max_demos is not None and demo_seed is not None and max_demos < len(demos):
                rng = task_rng(demo_seed, self.task, DEMO_STREAM)
                demos = [demos[i] for i in sorted(rng.choice(len(demos), max_demos, replace=False))]
            elif max_demos is not None:
                demos = demos[:max_demos]
            if not demos:
                raise DemoFileError(self.path, "no demos; expected groups data/demo_<i>", key="data")
            self.demos: list[str] = demos
            first_obs = grp[demos[0]].get("obs")
            if first_obs is None:
                raise DemoFileError(self.path, "missing key", demos[0], "obs")
            self.obs_keys: dict[str, list[str]] = self._resolve_keys(obs_keys, list(first_obs.keys()))
            self.image_keys: set[str] = set()
            for name, sources in self.obs_keys.items():
                ds = first_obs[stored_key(sources[0])]
                if is_image(ds.shape, ds.dtype):
                    if sources[0] in DERIVED_KEYS:
                        raise DemoFileError(
                            self.path, f"{sources[0]} is computed from a low-dim key", key=f"obs_keys.{name}"
                        )
                    if len(sources) > 1:
                        raise DemoFileError(
                            self.path, "images cannot be concatenated", key=f"obs_keys.{name}"
                        )
                    self.image_keys.add(name)
            self.lengths = np.zeros(len(demos), dtype=np.int64)
            self._actions: list[np.ndarray] = []
            self._cache: dict[str, list[np.ndarray]] = {k: [] for k in self.obs_keys}
            widths: dict[str, tuple[int, ...]] = {}  # each source's per-step shape in the first demo
            for i, demo in enumerate(demos):
                d = grp[demo]
                if "actions" not in d:
                    raise DemoFileError(self.path, "missing key", demo, "actions")
                actions = np.asarray(d["actions"][()], dtype=np.float32)
                if actions.ndim != 2 or actions.shape[0] == 0:
                    raise DemoFileError(
                        self.path, f"shape {actions.shape}; expected (T >= 1, action_dim)", demo, "actions"
                    )
                # checked once here, as the file is opened: NaNs would train into a poisoned checkpoint
                check_finite(self.path, demo, "actions", actions)
                first = self._actions[0].shape[1] if self._actions else actions.shape[1]
                check_like_first(self.path, demo, "actions", actions.shape[1], first)
                self._check_widths(d, demo, widths)
                self.lengths[i] = actions.shape[0]
                self._actions.append(actions)
                for name, sources in self.obs_keys.items():
                    if name in self.image_keys and not cache_images:
                        continue
                    self._cache[name].append(self._read_full(d, demo, int(self.lengths[i]), name, sources))
        self.action_dim = int(self._actions[0].shape[1])

    def _check_widths(self, d: h5py.Group, demo: str, widths: dict[str, tuple[int, ...]]) -> None:
        """Every demo's observations have the first demo's per-step shapes (else batches of two
        demos would fail in ``torch.stack`` without naming the file)."""
        for sources in self.obs_keys.values():
            for src in map(stored_key, sources):
                ds = d.get(f"obs/{src}")
                if ds is None:
                    raise DemoFileError(self.path, "missing key", demo, f"obs/{src}")
                shape = tuple(ds.shape[1:])
                check_like_first(self.path, demo, f"obs/{src}", shape, widths.setdefault(src, shape))

    def _resolve_keys(self, obs_keys: ObsKeys | None, available: list[str]) -> dict[str, list[str]]:
        if obs_keys is None:
            return {k: [k] for k in available}
        resolved = normalize_obs_keys(obs_keys)
        for name, sources in resolved.items():
            for s in sources:
                if stored_key(s) not in available:
                    raise DemoFileError(
                        self.path,
                        f"missing key (asked for by obs_keys.{name}); the file has {available}",
                        key=f"obs/{stored_key(s)}",
                    )
        return resolved

    def _read_full(self, d: h5py.Group, demo: str, n: int, name: str, sources: list[str]) -> np.ndarray:
        parts = []
        for s in sources:
            key = stored_key(s)
            if key not in d["obs"]:
                raise DemoFileError(self.path, "missing key", demo, f"obs/{key}")
            arr = d["obs"][key][()]
            if arr.shape[0] != n:
                raise DemoFileError(
                    self.path, f"length {arr.shape[0]}; expected {n} like actions", demo, f"obs/{key}"
                )
            if s in DERIVED_KEYS:
                try:
                    arr = DERIVED_KEYS[s].compute(arr)
                except ValueError as err:
                    raise DemoFileError(self.path, str(err), demo, f"obs/{key}") from err
            parts.append(arr)
        if name in self.image_keys:
            return to_upright(parts[0], self.image_convention)
        out = np.concatenate([np.asarray(p, dtype=np.float32).reshape(n, -1) for p in parts], axis=-1)
        check_finite(self.path, demo, f"obs/{'+'.join(sources)}", out)
        return out

    # h5py handles must not cross process boundaries: reopen in each DataLoader worker.
    def _handle(self) -> h5py.File:
        if self._file is None or self._pid != os.getpid():
            self._file = h5py.File(self.path, "r")
            self._pid = os.getpid()
        return self._file

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_file"], state["_pid"] = None, None
        return state

    @property
    def num_episodes(self) -> int:
        return len(self.demos)

    def actions(self, episode: int) -> np.ndarray:
        """All actions ``(T, A)`` of one episode (float32)."""
        return self._actions[episode]

    def obs(self, episode: int, key: str, steps: np.ndarray | None = None) -> np.ndarray:
        """Observation ``key`` of one episode at ``steps`` (any order, repeats allowed); all steps
        if ``None``."""
        cached = self._cache[key]
        if cached:
            return cached[episode] if steps is None else cached[episode][steps]
        ds = self._handle()[f"data/{self.demos[episode]}/obs/{self.obs_keys[key][0]}"]
        if steps is None:
            return to_upright(ds[()], self.image_convention)
        lo, hi = int(steps.min()), int(steps.max()) + 1
        block = ds[lo:hi]  # one contiguous read, then index in memory
        return to_upright(block[steps - lo], self.image_convention)

    def obs_into(self, episode: int, key: str, steps: np.ndarray, out: np.ndarray) -> None:
        """Write observation ``key`` of one episode at ``steps`` into ``out`` ``(len(steps), ...)``,
        upright: the same values as ``obs(episode, key, steps)``.

        A batch's frames are copied once, from the file's mapped pages (`MappedFrames`) or the
        read block straight into the batch, flipped upright in that one copy; ``obs`` makes two
        more copies (gather, flip) and the batch's stack a third, which kept LIBERO windows below
        1,000/s (docs/PERFORMANCE.md)."""
        cached = self._cache[key]
        if cached:
            copy_steps(cached[episode], 0, steps, out)
            return
        name = f"data/{self.demos[episode]}/obs/{self.obs_keys[key][0]}"
        out = upright_view(out, self.image_convention)  # written through, the copy comes out upright
        mapped = self._mapped.view(name, self._handle)
        if mapped is not None:
            copy_steps(mapped, 0, steps, out)
            return
        lo, hi = int(steps.min()), int(steps.max()) + 1
        copy_steps(self._handle()[name][lo:hi], lo, steps, out)  # one contiguous read

    def episode(self, episode: int) -> dict[str, Any]:
        """A whole episode: ``{"obs": {key: (T, ...)}, "actions": (T, A)}``."""
        return {"obs": {k: self.obs(episode, k) for k in self.obs_keys}, "actions": self.actions(episode)}

    def obs_shapes(self) -> dict[str, tuple[int, ...]]:
        """Per-step shape of each model observation key."""
        return {k: shape for k, (shape, _) in self.obs_specs().items()}

    def obs_specs(self) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
        """Per-step shape and dtype of each model observation key (read from the first step)."""
        first = {k: self.obs(0, k, np.zeros(1, dtype=np.int64)) for k in self.obs_keys}
        return {k: (tuple(v.shape[1:]), v.dtype) for k, v in first.items()}
