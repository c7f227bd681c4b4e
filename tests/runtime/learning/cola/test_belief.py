"""The belief over pedestrian modes: convergence under each mode, tracking a switch, floor, surprise."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import runtime  # noqa: F401  (registers the env)
from runtime.learning.cola.belief import Belief, BehaviourLikelihood
from runtime.scenarios.crosswalk.behaviours import BEHAVIOURS, Behaviour

MODES = ("well_behaved", "jaywalking")
KNOWN = {m: BEHAVIOURS[m] for m in MODES}
CYCLE = ["red"] * 60 + ["green"] * 50 + ["yellow"] * 20  # the env's default 6 s / 5 s / 2 s at 10 Hz
CODE = {"red": 0.0, "yellow": 1.0, "green": 2.0}


def _stream(modes_per_step: list[str], rng: np.random.Generator, speed_of=None):
    """Observations as the env makes them: the light advances, then a waiting pedestrian starts with
    the behaviour's probability for the new colour; a pedestrian that arrives is replaced by a new one."""
    phase = int(rng.integers(len(CYCLE)))
    d_ped, v_ped = 8.0, 0.0
    prev = None
    for t, mode in enumerate(modes_per_step):
        b = BEHAVIOURS[mode]
        light = CYCLE[(phase + t) % len(CYCLE)]
        if v_ped == 0.0 and d_ped > 0:
            if rng.random() < b.start_probability(light):
                v_ped = b.walking_speed if speed_of is None else speed_of(mode)
        if v_ped > 0:
            d_ped = max(d_ped - 0.1 * v_ped, 0.0)
            if d_ped == 0.0:
                v_ped = 0.0
        now = [30.0, d_ped, 5.0, v_ped, CODE[light]]
        yield np.array(now + (prev if prev is not None else now))
        prev = now
        if d_ped == 0.0 and v_ped == 0.0:  # next pedestrian arrives at the kerb
            d_ped = 8.0
            prev = None


@pytest.mark.parametrize("true_mode", MODES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_belief_converges_to_the_true_mode(true_mode: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    belief = Belief.from_behaviours(KNOWN)
    for obs in _stream([true_mode] * 3000, rng):
        belief.update(obs)
    assert belief.as_dict()[true_mode] > 0.95


@pytest.mark.parametrize("first,second", [MODES, MODES[::-1]])
def test_belief_tracks_a_switch(first: str, second: str) -> None:
    rng = np.random.default_rng(7)
    sticky = np.array([[0.999, 0.001], [0.001, 0.999]])
    belief = Belief.from_behaviours(KNOWN, transition=sticky)
    history = []
    for obs in _stream([first] * 2000 + [second] * 2000, rng):
        history.append(belief.update(obs).copy())
    i1, i2 = MODES.index(first), MODES.index(second)
    assert history[1999][i1] > 0.9  # believed the first mode just before the switch
    assert history[-1][i2] > 0.9  # and the second one after it
    # it switched well before the end: most of the last 1000 steps favour the new mode
    assert np.mean([h[i2] > 0.5 for h in history[-1000:]]) > 0.8


def test_floor_keeps_every_mode_possible() -> None:
    belief = Belief.from_behaviours(KNOWN, floor=0.01)
    # a pedestrian waiting through a green light: impossible for a well-behaved one
    waiting_on_green = np.array([30, 8, 5, 0, 2, 30, 8, 5, 0, 2], float)
    for _ in range(50):
        belief.update(waiting_on_green)
    assert belief.probs.min() >= 0.01 - 1e-12
    assert belief.as_dict()["jaywalking"] > 0.98
    assert abs(belief.probs.sum() - 1.0) < 1e-12


def test_forecast_follows_the_mode_chain() -> None:
    chain = np.array([[0.9, 0.1], [0.2, 0.8]])
    belief = Belief.from_behaviours(KNOWN, transition=chain, prior=[1.0, 0.0], floor=0.0)
    fc = belief.forecast(5)
    assert fc.shape == (5, 2)
    np.testing.assert_allclose(fc.sum(axis=1), 1.0)
    np.testing.assert_allclose(fc[0], [0.9, 0.1])
    np.testing.assert_allclose(fc[4], np.array([1.0, 0.0]) @ np.linalg.matrix_power(chain, 5))
    # stationary task: the forecast is the current belief
    flat = Belief.from_behaviours(KNOWN)
    np.testing.assert_allclose(flat.forecast(3), np.tile(flat.probs, (3, 1)))


def test_surprise_flags_a_pedestrian_no_known_mode_explains() -> None:
    runner = Behaviour("runner_test", "runs", {"red": 0.05, "yellow": 0.05, "green": 0.05}, walking_speed=3.0)
    belief = Belief(MODES, BehaviourLikelihood.from_behaviours([BEHAVIOURS[m] for m in MODES]))
    rng = np.random.default_rng(3)
    known = Belief.from_behaviours(KNOWN)
    for obs in _stream(["jaywalking"] * 500, rng):
        known.update(obs)
    assert known.max_surprise < 4.0  # a jaywalker's start (p = 0.03) is the most surprising known event
    # a running pedestrian: 3 m/s, explained by no mode
    running = np.array([30, 5, 5, runner.walking_speed, 0, 30, 5.3, 5, runner.walking_speed, 0], float)
    belief.update(running)
    assert belief.surprise > 20.0
    # unseen pedestrian: no evidence, no surprise, belief unchanged
    before = belief.probs.copy()
    belief.update(np.array([50, -1, 8, -1, -1, 51, -1, 8, -1, -1], float))
    assert belief.surprise == 0.0
    np.testing.assert_allclose(belief.probs, before)


def test_belief_on_the_real_env_identifies_the_mode() -> None:
    """A car that stops short of the crossing watches the pedestrian for the whole episode."""
    hits = {m: 0 for m in MODES}
    n = 15
    for mode in MODES:
        env = gym.make("numerla/Crosswalk-v0", config={"gap": 15, "behaviour": mode})
        for ep in range(n):
            obs, info = env.reset(seed=ep)
            belief = Belief.from_behaviours(KNOWN)
            for _ in range(150):  # 15 s: more than one full light cycle (13 s)
                obs, _, term, trunc, info = env.step(4)  # full brake
                belief.update(obs)  # every step after reset is a real transition
                if term or trunc:
                    break
            assert info["true_mode"] == mode
            hits[mode] += belief.as_dict()[mode] > 0.9
    assert hits["well_behaved"] >= 0.9 * n
    assert hits["jaywalking"] >= 0.9 * n


@pytest.mark.parametrize(
    "kwargs", [{"floor": 0.6}, {"floor": -0.1}, {"transition": np.array([[0.5, 0.4], [0.0, 1.0]])}]
)
def test_bad_belief_arguments_are_refused(kwargs) -> None:
    with pytest.raises(ValueError):
        Belief.from_behaviours(KNOWN, **kwargs)
