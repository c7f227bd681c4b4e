"""The crosswalk scene on highway-env's own classes: road, ego car, pedestrian, signal light, zebra.

World frame (metres; x along the road, y across it, y grows towards the near kerb, as on screen)::

    y = -7   far sidewalk (a far-kerb pedestrian waits here)
    y = -6   far kerb     ---------------------------------------------
    y = -4   oncoming lane centre            |zebra|
    y = -2   centre line  - - - - - - - - - -|     |- - - - - - - - - -
    y =  0   ego lane centre   car ->        |     |        destination
    y = +2   near kerb    ---------------------------------------------
    y = +3   near sidewalk (a near-kerb pedestrian waits here)
                                           x = CROSSING_X      x = DESTINATION_X

The car's centre starts `gap` metres before the crossing line `x = CROSSING_X` and arrives when its
centre reaches `DESTINATION_X = CROSSING_X + DESTINATION_AFTER`. The pedestrian walks along
`x = CROSSING_X`, `PATH_LENGTH` metres from one sidewalk to the other.

Both boxes are axis aligned (the car heads along +x, the pedestrian along -y or +y), so a collision
is a real overlap of the two rectangles: `|x_car - x_ped| < (CAR_LENGTH + PED_SIZE) / 2` and
`|y_car - y_ped| < (CAR_WIDTH + PED_SIZE) / 2`. highway-env's predictive check (which marks a solid
object crashed one frame before it touches) is not used.
"""

from __future__ import annotations

import math

import numpy as np
from highway_env.road.lane import LineType, StraightLane
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import RoadObject

from runtime.scenarios.crosswalk.behaviours import KERB_OFFSET, LIGHTS

LANE_WIDTH = 4.0
EGO_LANE_Y = 0.0
NEAR_KERB_Y = EGO_LANE_Y + LANE_WIDTH / 2  # +2
FAR_KERB_Y = EGO_LANE_Y - 1.5 * LANE_WIDTH  # -6
SIDEWALK_SETBACK = KERB_OFFSET  # a waiting pedestrian stands this far behind the kerb [m] (by default)
PATH_LENGTH = (NEAR_KERB_Y - FAR_KERB_Y) + 2 * SIDEWALK_SETBACK  # 10 m, sidewalk to sidewalk (by default)

CROSSING_X = 60.0
DESTINATION_AFTER = 20.0  # the car's destination lies this far past the crossing line [m]
DESTINATION_X = CROSSING_X + DESTINATION_AFTER
ROAD_LENGTH = 160.0
SENSING_RANGE = 15.0  # pedestrian and light read -1 until the crossing is this close [m]

CAR_LENGTH = 5.0
CAR_WIDTH = 2.0
PED_SIZE = 0.6  # the pedestrian's box is PED_SIZE x PED_SIZE [m]
ZEBRA_WIDTH = 3.0  # along the road [m]

# Conflict geometry in the rule file's terms (a near-kerb pedestrian):
# the boxes can overlap only while |to_crossing| < CONFLICT_HALF_LENGTH and the pedestrian's
# remaining distance d_ped lies in (PED_LANE_EXIT, PED_LANE_ENTRY).
CONFLICT_HALF_LENGTH = (CAR_LENGTH + PED_SIZE) / 2  # 2.8 m
PED_LANE_ENTRY = PATH_LENGTH - (SIDEWALK_SETBACK + NEAR_KERB_Y - EGO_LANE_Y - (CAR_WIDTH + PED_SIZE) / 2)  # 8.3
PED_LANE_EXIT = PED_LANE_ENTRY - (CAR_WIDTH + PED_SIZE)  # 5.7

# Longitudinal dynamics of the ego car (the 7 actions map to these accelerations).
THROTTLE_ACCELERATION = 4.0  # [m/s^2] at throttle 1.0 (0.5 -> 2, 0.25 -> 1)
BRAKE_DECELERATION = 8.0  # [m/s^2] at brake -1.0 (-0.5 -> 4, -0.25 -> 2), about 0.8 g
CAR_MAX_SPEED = 20.0  # [m/s]; the car never reverses (speed is clipped at 0)


def throttle_to_acceleration(throttle: float) -> float:
    """Throttle strength (positive) or brake strength (negative) -> longitudinal acceleration."""
    if throttle >= 0:
        return THROTTLE_ACCELERATION * throttle
    return BRAKE_DECELERATION * throttle


def build_road(np_random: np.random.Generator | None = None) -> Road:
    """A straight two-lane urban road: the ego lane (+x) and the oncoming lane (-x)."""
    network = RoadNetwork()
    network.add_lane(
        "w",
        "e",
        StraightLane(
            [0.0, EGO_LANE_Y],
            [ROAD_LENGTH, EGO_LANE_Y],
            width=LANE_WIDTH,
            line_types=(LineType.STRIPED, LineType.CONTINUOUS_LINE),
            speed_limit=CAR_MAX_SPEED,
        ),
    )
    network.add_lane(
        "e",
        "w",
        StraightLane(
            [ROAD_LENGTH, EGO_LANE_Y - LANE_WIDTH],
            [0.0, EGO_LANE_Y - LANE_WIDTH],
            width=LANE_WIDTH,
            line_types=(LineType.NONE, LineType.CONTINUOUS_LINE),
            speed_limit=CAR_MAX_SPEED,
        ),
    )
    return Road(network=network, np_random=np_random, record_history=False)


class CrosswalkCar(Vehicle):
    """The ego car: a highway-env `Vehicle` with purely longitudinal dynamics.

    `action["acceleration"]` is held over the step; speed is clipped to [0, CAR_MAX_SPEED] and the
    distance is integrated exactly for piecewise-constant acceleration (so braking to a stop
    travels exactly v^2 / (2 b)). Steering is always 0; the lane never changes, so the lane lookup
    of `Vehicle.on_state_update` is skipped (it dominated the step time).
    """

    LENGTH = CAR_LENGTH
    WIDTH = CAR_WIDTH
    MAX_SPEED = CAR_MAX_SPEED
    MIN_SPEED = 0.0

    def step(self, dt: float) -> None:
        a = float(self.action["acceleration"])
        v0 = self.speed
        v1 = v0 + a * dt
        if v1 < 0.0:  # stops within the step
            distance = v0 * v0 / (2.0 * -a) if a < 0 else 0.0
            v1 = 0.0
        elif v1 > self.MAX_SPEED:  # reaches the top speed within the step
            t1 = (self.MAX_SPEED - v0) / a if a > 0 else 0.0
            t1 = max(t1, 0.0)
            distance = 0.5 * (v0 + self.MAX_SPEED) * t1 + self.MAX_SPEED * (dt - t1)
            v1 = self.MAX_SPEED
        else:
            distance = 0.5 * (v0 + v1) * dt
        self.position[0] += distance
        self.speed = v1


class Pedestrian(RoadObject):
    """A pedestrian who waits at a kerb, then walks straight across the road along x = CROSSING_X.

    `speed` is 0 while waiting and after arrival, `walking_speed` while crossing. `remaining` is the
    distance left to the opposite sidewalk (the observation's d_ped). It waits `kerb_offset` metres
    behind its kerb and stops SIDEWALK_SETBACK beyond the other one, so its path is
    `8 + kerb_offset + 1` metres (PATH_LENGTH by default); the lane it enters first is reached
    after the same `d_ped` (PED_LANE_ENTRY for a near-kerb one) whatever the offset.
    """

    LENGTH = PED_SIZE
    WIDTH = PED_SIZE

    def __init__(self, road: Road, side: str = "near", kerb_offset: float = SIDEWALK_SETBACK) -> None:
        y0 = NEAR_KERB_Y + kerb_offset if side == "near" else FAR_KERB_Y - kerb_offset
        heading = -math.pi / 2 if side == "near" else math.pi / 2
        super().__init__(road, [CROSSING_X, y0], heading=heading, speed=0.0)
        self.side = side
        self.sign = -1.0 if side == "near" else 1.0  # direction of travel along y
        self.path_length = (NEAR_KERB_Y - FAR_KERB_Y) + kerb_offset + SIDEWALK_SETBACK
        self.travelled = 0.0
        self.started = False
        self.arrived = False
        self.walking_speed = 0.0
        self.solid = True
        self.check_collisions = False  # collisions are decided by the env's real-overlap test

    @property
    def remaining(self) -> float:
        return self.path_length - self.travelled

    def start(self, walking_speed: float) -> None:
        self.started = True
        self.walking_speed = walking_speed
        self.speed = walking_speed

    def step(self, dt: float) -> None:
        if not self.started or self.arrived:
            return
        self.speed = self.walking_speed
        step = min(self.speed * dt, self.path_length - self.travelled)
        self.travelled += step
        self.position[1] += self.sign * step
        if self.travelled >= self.path_length - 1e-9:
            self.travelled = self.path_length
            self.arrived = True
            self.speed = 0.0


class SignalLight(RoadObject):
    """The pedestrian signal light: cycles red -> green -> yellow -> red, advanced once per decision step.

    Time is kept in whole decision steps so that the cycle never drifts. `durations` are in steps.
    Not collidable; it stands on the near sidewalk just past the crossing.
    """

    LENGTH = 0.8
    WIDTH = 0.8
    CYCLE_ORDER: tuple[str, ...] = ("red", "green", "yellow")

    def __init__(self, road: Road, durations: dict[str, int], phase: int) -> None:
        super().__init__(road, [CROSSING_X + ZEBRA_WIDTH / 2 + 1.0, NEAR_KERB_Y + 1.5], heading=0.0, speed=0.0)
        self.collidable = False
        self.solid = False
        self.check_collisions = False
        self._bounds: list[tuple[int, str]] = []
        end = 0
        for color in self.CYCLE_ORDER:
            end += int(durations[color])
            self._bounds.append((end, color))
        self.cycle = end
        self.tick = int(phase) % self.cycle
        self.color = self._color_at(self.tick)

    def _color_at(self, tick: int) -> str:
        for end, color in self._bounds:
            if tick < end:
                return color
        raise AssertionError("tick outside the cycle")

    def advance(self) -> None:
        self.tick = (self.tick + 1) % self.cycle
        self.color = self._color_at(self.tick)

    @property
    def code(self) -> int:
        """The observation code: 0 red, 1 yellow, 2 green."""
        return LIGHTS.index(self.color)


class ZebraCrossing(RoadObject):
    """The zebra crossing: drawn on the road, never collides."""

    LENGTH = ZEBRA_WIDTH
    WIDTH = PATH_LENGTH - 2 * SIDEWALK_SETBACK

    def __init__(self, road: Road) -> None:
        super().__init__(road, [CROSSING_X, (NEAR_KERB_Y + FAR_KERB_Y) / 2], heading=0.0, speed=0.0)
        self.collidable = False
        self.solid = False
        self.check_collisions = False


def boxes_overlap(car: CrosswalkCar, pedestrian: Pedestrian) -> bool:
    """Real overlap of the car's and the pedestrian's (axis-aligned) boxes; touching is not overlap."""
    dx = abs(car.position[0] - pedestrian.position[0])
    dy = abs(car.position[1] - pedestrian.position[1])
    return dx < (CAR_LENGTH + PED_SIZE) / 2 and dy < (CAR_WIDTH + PED_SIZE) / 2
