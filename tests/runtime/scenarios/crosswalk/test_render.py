"""Headless rendering: frames are not black and show the pedestrian and the lit signal lamp."""

from __future__ import annotations

import numpy as np

from runtime.scenarios.crosswalk import render
from runtime.scenarios.crosswalk.env import ACTIONS, CrosswalkEnv


def _has_color(frame: np.ndarray, color: tuple[int, int, int]) -> int:
    return int(np.all(frame == np.array(color, dtype=frame.dtype), axis=-1).sum())


def test_rgb_array_frames_show_the_pedestrian_and_the_light():
    env = CrosswalkEnv(config={"gap": 15, "behaviour": "jaywalking"}, render_mode="rgb_array")
    _, info = env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (env.config["screen_height"], env.config["screen_width"], 3)
    assert frame.dtype == np.uint8 and frame.mean() > 30  # the dummy SDL driver gives all black
    assert _has_color(frame, render.PEDESTRIAN) > 10
    assert _has_color(frame, render.LIGHT_ON[info["light_state"]]) > 10
    assert _has_color(frame, render.ZEBRA) > 50
    lamps_seen = {info["light_state"]}
    for _ in range(140):  # the light cycles within 13 s
        _, _, terminated, truncated, info = env.step(ACTIONS.index(-1.0))
        frame = env.render()
        assert _has_color(frame, render.LIGHT_ON[info["light_state"]]) > 10
        lamps_seen.add(info["light_state"])
        if terminated or truncated:
            break
    assert lamps_seen == {"red", "yellow", "green"}
    env.close()
