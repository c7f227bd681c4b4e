"""A top view of the SUMO crosswalk with matplotlib (SUMO's own GUI needs a display and is not
installed by the `sumo` extra): road, sidewalks, zebra, the sensing line, the destination, the
pedestrian signal, the car and the pedestrian, in the network's coordinates."""

from __future__ import annotations

from typing import Any

import numpy as np

from runtime.scenarios.crosswalk import scene

_LIGHT_COLOURS = {"red": "#e02020", "yellow": "#f0c000", "green": "#20b040"}


def draw_top_view(env: Any, figure: Any = None, show: bool = False) -> tuple[Any, np.ndarray]:
    """Draw `env`'s current state; reuses `figure` if given. Returns (figure, RGB frame)."""
    import matplotlib

    if not show:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    if figure is None:
        figure = plt.figure(figsize=(8.0, 2.4), dpi=100)
    figure.clf()
    ax = figure.add_axes((0.0, 0.0, 1.0, 0.86))
    cx, near, far = env.crossing_x, env.near_kerb, env.far_kerb
    x0 = max(min(env.car_x - 15.0, cx - 40.0), -5.0)
    x1 = x0 + 70.0
    ax.add_patch(Rectangle((x0, near - 2.0), x1 - x0, 2.0, color="#c8c8c8"))  # near sidewalk
    ax.add_patch(Rectangle((x0, far), x1 - x0, 2.0, color="#c8c8c8"))  # far sidewalk
    ax.add_patch(Rectangle((x0, near), x1 - x0, far - near, color="#505050"))  # road
    ax.plot([x0, x1], [(near + far) / 2] * 2, color="white", linestyle=(0, (4, 4)), linewidth=1)
    half = scene.ZEBRA_WIDTH / 2
    y = near + 0.25
    while y + 0.5 <= far:
        ax.add_patch(Rectangle((cx - half, y), 2 * half, 0.5, color="white"))
        y += 1.0
    ax.axvline(cx - scene.SENSING_RANGE, color="#3070ff", linewidth=1, linestyle="--")
    ax.axvline(env.destination_x + scene.CAR_LENGTH / 2, color="#20a020", linewidth=2)
    ax.add_patch(Circle((cx + half + 1.0, near - 1.0), 0.6, color=_LIGHT_COLOURS[env.light]))
    car_colour = "#ff6060" if env.collision else "#32c800"
    ax.add_patch(Rectangle((env.car_x - scene.CAR_LENGTH / 2, env.car_y - scene.CAR_WIDTH / 2),
                           scene.CAR_LENGTH, scene.CAR_WIDTH, color=car_colour, ec="black"))  # fmt: skip
    if not env.pedestrian_arrived:
        ped_colour = "#ff2020" if env.collision else "#1040c0"
        ax.add_patch(Circle((env.ped_x, env.ped_y), scene.PED_SIZE / 2 + 0.2, color=ped_colour, ec="black"))
    ax.set_xlim(x0, x1)
    ax.set_ylim(near - 2.6, far + 2.0)
    ax.set_aspect("equal")
    ax.axis("off")
    status = "COLLISION" if env.collision else ("arrived" if env.arrived else "")
    figure.text(
        0.01, 0.9,
        f"SUMO  t={env.decision_steps / 10:.1f}s  v={env.car_speed:4.1f} m/s  gap={env.config['gap']:g} m  "
        f"mode={env.behaviour}  light={env.light}  {status}",
        fontsize=9,
    )  # fmt: skip
    figure.canvas.draw()
    frame = np.asarray(figure.canvas.buffer_rgba())[..., :3].copy()
    if show:
        plt.pause(0.001)
    return figure, frame
