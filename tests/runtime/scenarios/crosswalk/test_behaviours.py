"""The pedestrian mode registry and the optional Markov chain over modes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from runtime.scenarios.crosswalk import scene
from runtime.scenarios.crosswalk.behaviours import BEHAVIOURS, JAYWALKING, WELL_BEHAVED, Behaviour, register_behaviour
from runtime.scenarios.crosswalk.env import ACTIONS, CrosswalkEnv

FULL_BRAKE = ACTIONS.index(-1.0)


def test_the_paper_modes_and_their_per_step_start_probabilities():
    assert BEHAVIOURS["well_behaved"] is WELL_BEHAVED and BEHAVIOURS["jaywalking"] is JAYWALKING
    assert [WELL_BEHAVED.start_probability(light) for light in ("red", "yellow", "green")] == [0.0, 0.1, 1.0]
    assert len({JAYWALKING.start_probability(light) for light in ("red", "yellow", "green")}) == 1
    assert 0.0 < JAYWALKING.start_probability("red") < 1.0


def test_behaviour_validation():
    with pytest.raises(ValueError, match="no start probability"):
        Behaviour("half", "", {"red": 0.0})
    with pytest.raises(ValueError, match="not in \\[0, 1\\]"):
        Behaviour("bad", "", {"red": 2.0, "yellow": 0.0, "green": 0.0})
    with pytest.raises(ValueError, match="start_side"):
        Behaviour("side", "", {"red": 0.0, "yellow": 0.0, "green": 0.0}, start_side="middle")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="already registered"):
        register_behaviour(Behaviour("jaywalking", "", {"red": 0.0, "yellow": 0.0, "green": 0.0}))


def test_a_new_behaviour_plugs_in_without_touching_the_env():
    runner = register_behaviour(
        Behaviour("test_far_runner", "runs from the far kerb at once", {"red": 1.0, "yellow": 1.0, "green": 1.0},
                  walking_speed=3.0, start_side="far"),
        replace=True,
    )
    env = CrosswalkEnv(config={"gap": 15, "behaviour": runner.name})
    _, info = env.reset(seed=0)
    assert info["true_mode"] == runner.name
    assert env.pedestrian.position[1] == scene.FAR_KERB_Y - scene.SIDEWALK_SETBACK
    y0 = env.pedestrian.position[1]
    _, _, _, _, info = env.step(FULL_BRAKE)
    assert info["mode"]["v_ped"] == 3.0
    assert env.pedestrian.position[1] == pytest.approx(y0 + 0.3)  # walks towards +y at 3 m/s
    assert info["mode"]["d_ped"] == pytest.approx(scene.PATH_LENGTH - 0.3)


@pytest.mark.parametrize("offset", [-0.5, float("nan"), 10.5, "4"])
def test_kerb_offset_validation(offset):
    with pytest.raises(ValueError, match="kerb_offset"):
        Behaviour("bad_offset", "", {"red": 0.0, "yellow": 0.0, "green": 0.0}, kerb_offset=offset)


@pytest.mark.parametrize("side", ["near", "far"])
def test_a_pedestrian_waiting_further_back_walks_further_and_enters_the_lane_at_the_same_d_ped(side):
    back = register_behaviour(
        Behaviour("test_back_runner", "waits 4 m back, runs at once", {"red": 1.0, "yellow": 1.0, "green": 1.0},
                  walking_speed=4.0, start_side=side, kerb_offset=4.0),
        replace=True,
    )  # fmt: skip
    assert back.kerb_offset == 4.0 and WELL_BEHAVED.kerb_offset == scene.SIDEWALK_SETBACK
    env = CrosswalkEnv(config={"gap": 15, "behaviour": back.name})
    _, info = env.reset(seed=0)
    y0 = scene.NEAR_KERB_Y + 4.0 if side == "near" else scene.FAR_KERB_Y - 4.0
    assert env.pedestrian.position[1] == y0
    path = scene.NEAR_KERB_Y - scene.FAR_KERB_Y + 4.0 + scene.SIDEWALK_SETBACK  # 13 m
    assert info["mode"]["d_ped"] == path and info["mode"]["v_ped"] == 0.0
    # stopped car, pedestrian runs across: it ends SIDEWALK_SETBACK beyond the other kerb
    end = scene.FAR_KERB_Y - scene.SIDEWALK_SETBACK if side == "near" else scene.NEAR_KERB_Y + scene.SIDEWALK_SETBACK
    entered_at = None
    for _ in range(60):
        _, _, terminated, truncated, info = env.step(FULL_BRAKE)
        ped = env.pedestrian
        in_lane = abs(ped.position[1] - scene.EGO_LANE_Y) < (scene.CAR_WIDTH + scene.PED_SIZE) / 2
        if side == "near" and in_lane and entered_at is None:
            entered_at = info["mode"]["d_ped"]
        if ped.arrived:
            break
    assert env.pedestrian.arrived and env.pedestrian.position[1] == pytest.approx(end)
    assert info["mode"]["d_ped"] == 0.0 and info["mode"]["v_ped"] == 0.0
    if side == "near":  # the first step in the lane: within one step (0.4 m) past PED_LANE_ENTRY
        assert scene.PED_LANE_ENTRY - 0.4 <= entered_at < scene.PED_LANE_ENTRY


def test_the_mode_chain_is_off_by_default():
    env = CrosswalkEnv(config={"gap": 35, "behaviour": "jaywalking"})
    env.reset(seed=0)
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(FULL_BRAKE)
        assert info["true_mode"] == "jaywalking"


def test_the_mode_chain_follows_its_matrix():
    matrix = np.array([[0.9, 0.1], [0.3, 0.7]])
    names = ["well_behaved", "jaywalking"]
    env = CrosswalkEnv(config={"gap": 35, "behaviour": "well_behaved", "behaviours": names, "mode_chain": matrix.tolist()})
    counts = np.zeros((2, 2))
    for seed in range(20):  # braking: every episode runs to the 250-step limit
        _, info = env.reset(seed=seed)
        previous = names.index(info["true_mode"])
        while True:
            _, _, terminated, truncated, info = env.step(FULL_BRAKE)
            current = names.index(info["true_mode"])
            counts[previous, current] += 1
            previous = current
            if terminated or truncated:
                break
    assert counts.sum() == 20 * 250
    for i in range(2):
        n = counts[i].sum()
        assert n > 500
        # chi-square goodness of fit of each row; p < 1e-4 would be a real disagreement
        p = stats.chisquare(counts[i], f_exp=n * matrix[i]).pvalue
        assert p > 1e-4, (i, counts[i] / n)


def test_an_absorbing_chain_switches_once_and_stays():
    env = CrosswalkEnv(config={"gap": 35, "behaviour": "well_behaved", "behaviours": ["well_behaved", "jaywalking"],
                               "mode_chain": [[0.0, 1.0], [0.0, 1.0]]})
    _, info = env.reset(seed=1)
    assert info["true_mode"] == "well_behaved"  # the mode in force now; it governs the next step
    modes = [env.step(FULL_BRAKE)[4]["true_mode"] for _ in range(10)]
    assert modes == ["jaywalking"] * 10
