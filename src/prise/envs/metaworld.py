"""MetaWorld v3 environments that yield the same observation dict as our generated demo files.

Observation keys (the contract with the data and the models):

- ``state``: the full 39-d MetaWorld observation (float32);
- ``proprio``: the 8-d proprioception the PRISE reference used, ``state[:4] + state[18:22]``;
- ``<camera>_rgb``: an upright ``(size, size, 3)`` uint8 frame, in pixel mode only.
"""

from __future__ import annotations

import functools
import gc
import os
from typing import Any

import numpy as np

from prise.core.image_convention import METAWORLD_CORNER, to_upright

os.environ.setdefault("MUJOCO_GL", "egl")

PROPRIO_INDEX = np.r_[0:4, 18:22]
# the low-dim observations `MetaWorldEnv.observation` gives, with their widths
LOWDIM_WIDTHS = {"state": 39, "proprio": len(PROPRIO_INDEX)}

INSTRUCTIONS: dict[str, str] = {
    "assembly": "pick up the nut and place it onto the peg",
    "basketball": "dunk the basketball into the basket",
    "bin-picking": "grasp the puck from one bin and place it into the other bin",
    "box-close": "grasp the cover and close the box with it",
    "button-press-topdown": "press a button from the top",
    "button-press-topdown-wall": "bypass a wall and press a button from the top",
    "button-press": "press a button",
    "button-press-wall": "bypass a wall and press a button",
    "coffee-button": "push a button on the coffee machine",
    "coffee-pull": "pull a mug from a coffee machine",
    "coffee-push": "push a mug under a coffee machine",
    "dial-turn": "rotate a dial 180 degrees",
    "disassemble": "pick a nut out of a peg",
    "door-close": "close a door with a revolving joint",
    "door-lock": "lock the door by rotating the lock clockwise",
    "door-open": "open a door with a revolving joint",
    "door-unlock": "unlock the door by rotating the lock counter-clockwise",
    "hand-insert": "insert the gripper into a hole",
    "drawer-close": "push and close a drawer",
    "drawer-open": "open a drawer",
    "faucet-open": "rotate the faucet counter-clockwise",
    "faucet-close": "rotate the faucet clockwise",
    "hammer": "hammer a screw on the wall",
    "handle-press-side": "press a handle down sideways",
    "handle-press": "press a handle down",
    "handle-pull-side": "pull a handle up sideways",
    "handle-pull": "pull a handle up",
    "lever-pull": "pull a lever down 90 degrees",
    "pick-place-wall": "pick a puck, bypass a wall and place the puck",
    "pick-out-of-hole": "pick up a puck from a hole",
    "pick-place": "pick and place a puck to a goal",
    "plate-slide": "slide a plate into a cabinet",
    "plate-slide-side": "slide a plate into a cabinet sideways",
    "plate-slide-back": "get a plate from the cabinet",
    "plate-slide-back-side": "get a plate from the cabinet sideways",
    "peg-insert-side": "insert a peg sideways",
    "peg-unplug-side": "unplug a peg sideways",
    "soccer": "kick a soccer ball into the goal",
    "stick-push": "grasp a stick and push a box using the stick",
    "stick-pull": "grasp a stick and pull a box with the stick",
    "push": "push the puck to a goal",
    "push-wall": "bypass a wall and push a puck to a goal",
    "push-back": "pull a puck to a goal",
    "reach": "reach a goal position",
    "reach-wall": "bypass a wall and reach a goal",
    "shelf-place": "pick and place a puck onto a shelf",
    "sweep-into": "sweep a puck into a hole",
    "sweep": "sweep a puck off the table",
    "window-open": "push and open a window",
    "window-close": "push and close a window",
}


def instruction_for(task: str) -> str:
    """The language instruction of a MetaWorld task (after the benchmark's task descriptions)."""
    return INSTRUCTIONS.get(task.removesuffix("-v3"), task.removesuffix("-v3").replace("-", " "))


def image_key(camera: str) -> str:
    """Observation key of a camera's frames, in LIBERO's naming style (``agentview_rgb``)."""
    return f"{camera}_rgb"


@functools.lru_cache(maxsize=16)
def _benchmark(task: str, seed: int) -> Any:
    """``metaworld.MT1(task, seed)``: its 50 goal variations. Building one costs ~0.6 s (it builds an
    env to sample them) and it is read-only, so the environments of one process share it."""
    import metaworld

    return metaworld.MT1(task, seed=seed)


class MetaWorldEnv:
    """One MetaWorld v3 task whose ``reset``/``step`` return our observation dict.

    Args:
        task: MT50 task name, e.g. ``"reach-v3"``.
        seed: seeds the benchmark's goal variations and the env's RNG.
        pixels: also render ``<camera>_rgb`` frames.
        camera: MuJoCo camera name (the PRISE reference used ``corner``).
        size: frame height and width in pixels.
        fast_render: turn off shadows and reflections (about 4x faster in software GL, nearly
            identical images); ``False`` keeps MetaWorld's default look.
        renderable: allow :meth:`render` (for videos) even when observations carry no frames.
        video_size: height and width of :meth:`render`'s frames (videos), when larger than
            ``size``: pixel observations keep ``size``, and a second renderer of the same scene
            and look draws the video, only in envs that are rendered. ``None``: ``size``.
    """

    def __init__(
        self,
        task: str,
        seed: int = 0,
        pixels: bool = False,
        camera: str = "corner",
        size: int = 84,
        fast_render: bool = True,
        renderable: bool = False,
        video_size: int | None = None,
    ) -> None:
        self.task, self.pixels, self.camera, self.size = task, pixels, camera, size
        self.video_size = max(size, video_size or size)
        self._video_renderer: Any = None  # made on the first render() at video_size
        self.benchmark = _benchmark(task, seed)
        self.variations = list(self.benchmark.train_tasks)
        kwargs: dict[str, Any] = {}
        if pixels or renderable:
            kwargs = {"render_mode": "rgb_array", "camera_name": camera, "width": size, "height": size}
        self.env = self.benchmark.train_classes[task](**kwargs)
        if kwargs and fast_render:
            # Must happen before the first render creates the GL context (shadow map size is read then).
            self.env.model.vis.quality.shadowsize = 0
            self.env.model.light_castshadow[:] = 0
            self.env.model.mat_reflectance[:] = 0
        self.env.set_task(self.variations[0])
        self.max_path_length: int = int(self.env.max_path_length)
        self._rng = np.random.default_rng(seed)

    def reset(self, variation: int | None = None, seed: int | None = None) -> dict[str, np.ndarray]:
        """Start an episode on goal variation ``variation`` (random from the env's own seed if ``None``)."""
        v = int(self._rng.integers(len(self.variations))) if variation is None else variation
        self.env.set_task(self.variations[v % len(self.variations)])
        state, _ = self.env.reset(seed=seed)
        return self.observation(state)

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, dict[str, Any]]:
        """Apply ``action``; returns (obs, reward, success, info)."""
        state, reward, _, _, info = self.env.step(np.clip(action, -1.0, 1.0))
        return self.observation(state), float(reward), bool(info["success"]), info

    def observation(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Build the observation dict from a raw 39-d state (and a render in pixel mode)."""
        state = np.asarray(state, dtype=np.float32)
        obs = {"state": state, "proprio": state[PROPRIO_INDEX]}
        if self.pixels:
            obs[image_key(self.camera)] = self._frame(self.env.mujoco_renderer)
        return obs

    def render(self) -> np.ndarray:
        """An upright RGB frame from the configured camera, ``video_size`` pixels square."""
        if self.video_size == self.size:
            return self._frame(self.env.mujoco_renderer)
        if self._video_renderer is None:
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            self._video_renderer = MujocoRenderer(
                self.env.model, self.env.data, width=self.video_size, height=self.video_size,
                camera_name=self.camera,
            )  # fmt: skip
        return self._frame(self._video_renderer)

    @staticmethod
    def _frame(renderer: Any) -> np.ndarray:
        viewer = getattr(renderer, "viewer", None)
        if viewer is not None:  # several GL contexts in one process: bind this one before drawing
            viewer.make_context_current()
        frame = renderer.render("rgb_array")
        return to_upright(np.asarray(frame, dtype=np.uint8), METAWORLD_CORNER)

    def depth(self) -> np.ndarray:
        """An upright depth frame (for checks of the image convention)."""
        frame = self.env.mujoco_renderer.render("depth_array")
        return to_upright(np.asarray(frame)[..., None], METAWORLD_CORNER)[..., 0]

    def close(self) -> None:
        """Free the GL contexts now, so their finalizers cannot wipe a later env's GL objects."""
        if self._video_renderer is not None:
            self._video_renderer.close()
            self._video_renderer = None
        self.env.close()
        self.env = None  # type: ignore[assignment]
        gc.collect()
