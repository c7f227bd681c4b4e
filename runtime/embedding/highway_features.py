"""Feature binding from highway-env's state to the mode variables of `rules/highway.ssc`.

For highway-env's own `highway-fast-v0` (and `highway-v0`) with `DiscreteMetaAction`. The mode is
read from the simulator (`env.unwrapped.vehicle`, `road.neighbour_vehicles`, the lane index), not
from the normalised observation, so the rules speak in metres and m/s:

| variable | meaning |
|---|---|
| `v` | own speed (m/s) |
| `gap`, `closing` | bumper-to-bumper gap (m) to the vehicle ahead in the current lane, and own speed minus its speed (m/s, > 0 when approaching) |
| `gap_left`, `closing_left`, `gap_right`, `closing_right` | the same for the lane on the left / right (lane id - 1 / + 1, as `LANE_LEFT` / `LANE_RIGHT` move) |
| `rear_left`, `rear_closing_left`, `rear_right`, `rear_closing_right` | gap to the vehicle behind in that lane, and its speed minus own speed (> 0 when it is catching up) |
| `left_lane`, `right_lane` | `present` or `absent` |

A lane with no vehicle within `SENSING` metres reads as gap `SENSING` and closing 0; a missing lane
reads the same (with `absent`), so rules that ignore the flag see a harmless value. Gaps are
clamped to `[GAP_MIN, SENSING]`: a vehicle alongside gives a negative gap down to -LENGTH.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

SENSING = 150.0  # m: the range of the binding; "nothing ahead" reads as this gap
GAP_MIN = -10.0  # m: overlapping vehicles (alongside, or crashed)
MODE_NAMES = (
    "v",
    "gap",
    "closing",
    "gap_left",
    "closing_left",
    "gap_right",
    "closing_right",
    "rear_left",
    "rear_closing_left",
    "rear_right",
    "rear_closing_right",
    "left_lane",
    "right_lane",
)


def highway_mode(env: gym.Env) -> dict[str, float | str]:
    """The mode of the ego vehicle of a highway-env env (any wrapper depth)."""
    base: Any = env.unwrapped
    ego = base.vehicle
    road = base.road
    lane_index = ego.lane_index
    _from, _to, lane_id = lane_index
    n_lanes = len(road.network.graph[_from][_to])
    mode: dict[str, float | str] = {"v": float(ego.speed)}
    mode["gap"], mode["closing"], _, _ = _lane(road, ego, lane_index)
    for side, other in (("left", lane_id - 1), ("right", lane_id + 1)):
        present = 0 <= other < n_lanes
        mode[f"{side}_lane"] = "present" if present else "absent"
        if present:
            g, c, rg, rc = _lane(road, ego, (_from, _to, other))
        else:
            g, c, rg, rc = SENSING, 0.0, SENSING, 0.0
        mode[f"gap_{side}"], mode[f"closing_{side}"] = g, c
        mode[f"rear_{side}"], mode[f"rear_closing_{side}"] = rg, rc
    return mode


def _lane(road: Any, ego: Any, lane_index: Any) -> tuple[float, float, float, float]:
    """(gap ahead, closing ahead, gap behind, closing from behind) in one lane."""
    front, rear = road.neighbour_vehicles(ego, lane_index)
    lane = road.network.get_lane(lane_index)
    s = lane.local_coordinates(ego.position)[0]
    gap, closing, rear_gap, rear_closing = SENSING, 0.0, SENSING, 0.0
    if front is not None:
        d = lane.local_coordinates(front.position)[0] - s - (front.LENGTH + ego.LENGTH) / 2
        if d < SENSING:
            gap, closing = _clamp(d), float(ego.speed - front.speed)
    if rear is not None:
        d = s - lane.local_coordinates(rear.position)[0] - (rear.LENGTH + ego.LENGTH) / 2
        if d < SENSING:
            rear_gap, rear_closing = _clamp(d), float(rear.speed - ego.speed)
    return gap, closing, rear_gap, rear_closing


def _clamp(d: float) -> float:
    return float(min(max(d, GAP_MIN), SENSING))


class HighwayFeatures:
    """`features(obs, info)` for `SafetyShield`: reads the mode from the wrapped env's simulator."""

    def __init__(self, env: gym.Env) -> None:
        self.env = env

    def __call__(self, obs: Any, info: dict[str, Any]) -> dict[str, float | str]:
        return highway_mode(self.env)
