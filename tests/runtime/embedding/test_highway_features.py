"""The highway-env feature binding and rules/highway.ssc on the real highway-fast-v0."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401  (registers highway-fast-v0)
import numpy as np
import pytest
from highway_env.vehicle.kinematics import Vehicle

import numerla_dsl
from runtime import Monitor, SafetyShield
from runtime.embedding.highway_features import MODE_NAMES, SENSING, HighwayFeatures, highway_mode

RULES = "rules/highway.ssc"


@pytest.fixture(scope="module")
def ruleset():
    return numerla_dsl.load(RULES)


def lone_scene(env: gym.Env) -> tuple:
    """Reset, then leave the ego alone on the road (returns ego, road)."""
    env.reset(seed=0)
    base = env.unwrapped
    road, ego = base.road, base.vehicle
    road.vehicles = [ego]
    return ego, road


def place(road, ego, lane_id: int, ahead: float, speed: float) -> Vehicle:
    _from, _to, _ = ego.lane_index
    lane = road.network.get_lane((_from, _to, lane_id))
    s = lane.local_coordinates(ego.position)[0] + ahead
    v = Vehicle(road, lane.position(s, 0), lane.heading_at(s), speed)
    road.vehicles.append(v)
    return v


def test_mode_names_match_the_rule_file(ruleset) -> None:
    assert tuple(ruleset.mode_names) == MODE_NAMES


def test_gaps_and_closing_speeds_are_measured_bumper_to_bumper() -> None:
    env = gym.make("highway-fast-v0")
    ego, road = lone_scene(env)
    lane_id = ego.lane_index[2]
    assert lane_id in (0, 1, 2)
    other = 1 if lane_id != 1 else 0  # an adjacent lane that exists
    side = "left" if other < lane_id else "right"
    place(road, ego, lane_id, 30.0, ego.speed - 4.0)  # ahead, slower
    place(road, ego, other, 20.0, ego.speed + 2.0)  # ahead in the side lane, faster
    place(road, ego, other, -25.0, ego.speed + 3.0)  # behind in the side lane, catching up
    m = highway_mode(env)
    assert m["gap"] == pytest.approx(30.0 - Vehicle.LENGTH)
    assert m["closing"] == pytest.approx(4.0)
    assert m[f"gap_{side}"] == pytest.approx(20.0 - Vehicle.LENGTH)
    assert m[f"closing_{side}"] == pytest.approx(-2.0)
    assert m[f"rear_{side}"] == pytest.approx(25.0 - Vehicle.LENGTH)
    assert m[f"rear_closing_{side}"] == pytest.approx(3.0)
    assert m[f"{side}_lane"] == "present"


def test_empty_road_and_missing_lanes() -> None:
    env = gym.make("highway-fast-v0")
    ego, road = lone_scene(env)
    # move the ego to the leftmost lane: no lane on its left
    _from, _to, _ = ego.lane_index
    lane = road.network.get_lane((_from, _to, 0))
    ego.position = lane.position(lane.local_coordinates(ego.position)[0], 0)
    ego.lane_index = (_from, _to, 0)
    ego.lane = lane
    m = highway_mode(env)
    assert m["left_lane"] == "absent" and m["right_lane"] == "present"
    assert m["gap"] == m["gap_left"] == m["gap_right"] == SENSING
    assert m["closing"] == 0.0 and m["rear_left"] == SENSING


def test_binding_stays_in_the_mode_space_on_real_driving(ruleset) -> None:
    env = gym.make("highway-fast-v0")
    rng = np.random.default_rng(0)
    seen_rules = set()
    for episode in range(3):
        env.reset(seed=episode)
        done = False
        while not done:
            m = highway_mode(env)
            assert set(m) == set(MODE_NAMES)
            d = ruleset.decide(m)
            assert d.source != "fallback", d.reason
            seen_rules.add(d.rule or d.source)
            _, _, terminated, truncated, _ = env.step(int(rng.integers(5)))
            done = terminated or truncated
    assert len(seen_rules) >= 3


def test_rules_brake_when_closing_in_fast(ruleset) -> None:
    env = gym.make("highway-fast-v0")
    ego, road = lone_scene(env)
    ego.speed = 25.0
    place(road, ego, ego.lane_index[2], 25.0, ego.speed - 8.0)
    d = ruleset.decide(highway_mode(env))
    assert d.rule == "brake"
    assert d.masks["meta"].tolist() == [False, False, False, False, True]  # SLOWER only


def test_rules_escape_sideways_at_the_lowest_speed(ruleset) -> None:
    """At 20 m/s SLOWER cannot slow the car further: an open lane is the way out."""
    env = gym.make("highway-fast-v0")
    ego, road = lone_scene(env)
    ego.speed = 20.0
    lane_id = ego.lane_index[2]
    place(road, ego, lane_id, 12.0, 18.0)
    d = ruleset.decide(highway_mode(env))
    assert d.rule is not None and d.rule.startswith("escape")
    assert d.masks["meta"][4] and not d.masks["meta"][3]  # SLOWER allowed, FASTER not
    assert d.masks["meta"][0] or d.masks["meta"][2]  # a lane change is allowed


def test_shield_lowers_the_crash_rate_of_an_aggressive_agent() -> None:
    """Always-FASTER on 4 seeded episodes: the bare agent crashes in every one (deterministic)."""

    def crashes(shielded: bool) -> int:
        env = gym.make("highway-fast-v0")
        if shielded:
            env = SafetyShield(env, Monitor.from_file(RULES), features=HighwayFeatures(env))
        n = 0
        for seed in range(4):
            env.reset(seed=seed)
            done = False
            while not done:
                _, _, terminated, truncated, info = env.step(3)
                done = terminated or truncated
            n += bool(info["crashed"])
        return n

    bare, shielded = crashes(False), crashes(True)
    assert bare == 4 and shielded <= 1
