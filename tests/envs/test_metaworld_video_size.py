"""A pixel MetaWorld env that is recorded draws its video at 128 px with a second renderer of the
same scene and look, while its observations keep the data's 84 px frames."""

from __future__ import annotations

import numpy as np
from PIL import Image

from prise.envs.factory import METAWORLD_VIDEO_SIZE, make_env
from prise.envs.metaworld import LOWDIM_WIDTHS


def test_a_recorded_pixel_env_renders_its_video_at_128_and_observes_at_84() -> None:
    env_args = {"type": "metaworld", "env_name": "reach-v3", "generation": {"obs": "pixels"}}
    recorded, plain = (
        make_env("reach-v3", env_args, seed=0, renderable=True),
        make_env("reach-v3", env_args, seed=0),
    )
    try:
        for env in (recorded, plain):
            env.reset(variation=0, seed=0)
        obs, *_ = recorded.step(np.zeros(4))
        plain_obs, *_ = plain.step(np.zeros(4))
        assert np.array_equal(obs["corner_rgb"], plain_obs["corner_rgb"])  # observations as before
        assert {k: v.shape for k, v in obs.items() if k != "corner_rgb"} == {
            k: (w,) for k, w in LOWDIM_WIDTHS.items()
        }  # the widths a foreign LeRobot set's keys are checked against
        video = recorded.render()
        assert obs["corner_rgb"].shape == (84, 84, 3) and video.shape == (METAWORLD_VIDEO_SIZE,) * 2 + (3,)
        shrunk = np.asarray(Image.fromarray(video).resize((84, 84), Image.BILINEAR), dtype=int)
        assert np.abs(shrunk - obs["corner_rgb"]).mean() < 5  # the same view, upright, same lighting
        assert plain.render().shape == (84, 84, 3)  # an env nobody records draws no second view
    finally:
        recorded.close()
        plain.close()
