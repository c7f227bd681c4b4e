"""Drawing the crosswalk on highway-env's viewer: sidewalks, zebra, signal light, pedestrian, HUD.

`CrosswalkViewer` is highway-env's `EnvViewer` with the scene's own objects drawn between the road
and the traffic (so the car is drawn over the zebra). Headless use needs
`SDL_VIDEODRIVER=offscreen`; SDL's `dummy` driver makes highway-env skip drawing (black frames).
"""

from __future__ import annotations

import os
import warnings
from typing import TYPE_CHECKING

import numpy as np
import pygame
from highway_env.envs.common.graphics import EnvViewer
from highway_env.road.graphics import LaneGraphics, RoadGraphics, WorldSurface

from runtime.scenarios.crosswalk import scene

if TYPE_CHECKING:
    from runtime.scenarios.crosswalk.env import CrosswalkEnv

ASPHALT = (100, 100, 100)
SIDEWALK = (175, 175, 165)
ZEBRA = (245, 245, 245)
PEDESTRIAN = (120, 40, 200)
PEDESTRIAN_HIT = (255, 40, 40)
LIGHT_BOX = (30, 30, 30)
LIGHT_ON = {"red": (255, 30, 30), "yellow": (255, 210, 0), "green": (40, 230, 60)}
LIGHT_OFF = {"red": (70, 20, 20), "yellow": (70, 60, 10), "green": (20, 60, 20)}
SENSING_LINE = (140, 200, 255)
DESTINATION_LINE = (20, 20, 20)


def _rect(surface: WorldSurface, x0: float, y0: float, x1: float, y1: float) -> pygame.Rect:
    (px0, py0), (px1, py1) = surface.pos2pix(x0, y0), surface.pos2pix(x1, y1)
    return pygame.Rect(min(px0, px1), min(py0, py1), max(abs(px1 - px0), 1), max(abs(py1 - py0), 1))


def draw_ground(env: CrosswalkEnv, surface: WorldSurface) -> None:
    """Asphalt, sidewalks, lane markings, zebra, the sensing boundary and the destination line."""
    surface.fill(ASPHALT)
    far, near = scene.FAR_KERB_Y, scene.NEAR_KERB_Y
    pygame.draw.rect(surface, SIDEWALK, _rect(surface, -50, near, scene.ROAD_LENGTH + 50, near + 40))
    pygame.draw.rect(surface, SIDEWALK, _rect(surface, -50, far - 40, scene.ROAD_LENGTH + 50, far))
    for _from, tos in env.road.network.graph.items():
        for lanes in tos.values():
            for lane in lanes:
                LaneGraphics.display(lane, surface)
    half = scene.ZEBRA_WIDTH / 2
    y = far + 0.25
    while y + 0.5 <= near:
        pygame.draw.rect(surface, ZEBRA, _rect(surface, scene.CROSSING_X - half, y, scene.CROSSING_X + half, y + 0.5))
        y += 1.0
    x_sense = scene.CROSSING_X - scene.SENSING_RANGE
    pygame.draw.line(surface, SENSING_LINE, surface.pos2pix(x_sense, near), surface.pos2pix(x_sense, -2.0), 1)
    x_dest = scene.DESTINATION_X + scene.CAR_LENGTH / 2
    pygame.draw.line(surface, DESTINATION_LINE, surface.pos2pix(x_dest, near), surface.pos2pix(x_dest, -2.0), 2)


def draw_light(env: CrosswalkEnv, surface: WorldSurface) -> None:
    """A three-lamp signal head on the near sidewalk; the lit lamp is bright."""
    light = env.light
    x, y = light.position
    box = _rect(surface, x - 0.7, y - 0.2, x + 3.1, y + 1.2)
    pygame.draw.rect(surface, LIGHT_BOX, box)
    radius = max(surface.pix(0.5), 3)
    for i, color in enumerate(("red", "yellow", "green")):
        center = surface.pos2pix(x + 1.2 * i, y + 0.5)
        lamp = LIGHT_ON[color] if light.color == color else LIGHT_OFF[color]
        pygame.draw.circle(surface, lamp, center, radius)


def draw_pedestrian(env: CrosswalkEnv, surface: WorldSurface) -> None:
    ped = env.pedestrian
    center = surface.vec2pix(ped.position)
    color = PEDESTRIAN_HIT if env.collision else PEDESTRIAN
    radius = max(surface.pix(scene.PED_SIZE / 2 + 0.3), 3)  # drawn a little larger than its box, to be seen
    pygame.draw.circle(surface, color, center, radius)
    pygame.draw.circle(surface, (0, 0, 0), center, radius, 1)


def draw_hud(env: CrosswalkEnv, surface: WorldSurface) -> None:
    font = pygame.font.Font(None, 18)
    seen = env.to_crossing <= scene.SENSING_RANGE
    status = "COLLISION" if env.collision else ("arrived" if env.arrived else "")
    text = (
        f"t={env.decision_steps / 10:.1f}s  v={env.vehicle.speed:4.1f} m/s  gap={env.config['gap']:g} m  "
        f"mode={env.mode.name}  light={env.light.color}{'' if seen else ' (unseen)'}  {status}"
    )
    surface.blit(font.render(text, True, (0, 0, 0), (235, 235, 235)), (4, 4))


class CrosswalkViewer(EnvViewer):
    """highway-env's viewer, drawing the crosswalk's own objects between the road and the car."""

    def __init__(self, env: CrosswalkEnv, config: dict | None = None) -> None:
        if os.environ.get("SDL_VIDEODRIVER") == "dummy":
            warnings.warn(
                "SDL_VIDEODRIVER=dummy makes highway-env draw nothing (black frames); use 'offscreen'",
                RuntimeWarning,
                stacklevel=3,
            )
        elif env.render_mode == "rgb_array" and "SDL_VIDEODRIVER" not in os.environ and not os.environ.get("DISPLAY"):
            os.environ["SDL_VIDEODRIVER"] = "offscreen"  # headless: draw without a window
        super().__init__(env, config)

    def window_position(self) -> np.ndarray:
        # follow the car along the road, centred across it, never so far back that the crossing is cut off
        x = max(float(self.env.vehicle.position[0]), scene.CROSSING_X - 40.0)
        return np.array([x, (scene.NEAR_KERB_Y + scene.FAR_KERB_Y) / 2])

    def display(self) -> None:
        if not self.enabled:
            return
        env = self.env
        self.sim_surface.move_display_window_to(self.window_position())
        draw_ground(env, self.sim_surface)
        draw_light(env, self.sim_surface)
        draw_pedestrian(env, self.sim_surface)
        env.vehicle.color = (255, 100, 100) if env.collision else (50, 200, 0)
        RoadGraphics.display_traffic(
            env.road,
            self.sim_surface,
            simulation_frequency=env.config["simulation_frequency"],
            offscreen=self.offscreen,
        )
        draw_hud(env, self.sim_surface)
        if not self.offscreen:
            self.screen.blit(self.sim_surface, (0, 0))
            if env.config["real_time_rendering"]:
                self.clock.tick(env.config["simulation_frequency"])
            pygame.display.flip()
