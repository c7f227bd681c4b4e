"""Non-stationary scenarios: chain parsing, and episodes that record the switches the env makes."""

import numpy as np
import pytest

from runtime.applications.experiment.chains import PRESETS, ModeChain, parse_chain
from runtime.applications.experiment.episodes import run_chunk
from runtime.applications.experiment.plan import Plan


def test_parse_chain_presets_and_matrices():
    assert parse_chain("switch_from_jw") is PRESETS["switch_from_jw"]
    c = parse_chain("0.9,0.1;0.2,0.8@jaywalking")
    assert c.initial == "jaywalking" and c.matrix == ((0.9, 0.1), (0.2, 0.8))
    assert parse_chain("1,0;0,1").initial == "well_behaved"
    for bad in ("nope", "0.5,0.6;0.5,0.5", "1,0,0;0,1,0", "0.5,x;0.5,0.5", "1,0;0,1@runner"):
        with pytest.raises(ValueError):
            parse_chain(bad)


def test_chain_episodes_record_every_switch_and_stationary_ones_none():
    flip = ModeChain("flip", "well_behaved", ((0.0, 1.0), (1.0, 0.0)))  # switches after every step
    plan = Plan(seed=3, episodes=2, scenarios=("jaywalking",), tasks=(25,), methods=("rl",), chains=(flip,))
    eps = [e for chunk in plan.chunks(10) for e in run_chunk(chunk)]
    stationary = [e for e in eps if e["scenario"] == "jaywalking"]
    flipping = [e for e in eps if e["scenario"] == "flip"]
    assert all(e["switches"] == 0 and e["mode_trace"] == "jaywalking@0" for e in stationary)
    for e in flipping:
        trace = e["mode_trace"].split()
        # the mode after the last step is drawn too, so there is one switch per step
        assert e["switches"] == e["steps"] == len(trace) - 1
        assert [t.split("@")[0] for t in trace[:3]] == ["well_behaved", "jaywalking", "well_behaved"]
        assert [int(t.split("@")[1]) for t in trace] == list(range(len(trace)))


def test_chain_scenarios_get_their_own_seed_streams():
    plan = Plan(seed=0, episodes=3, scenarios=(), tasks=(15,), methods=("rl",), chains=tuple(PRESETS.values()))
    seeds = {s.scenario: [] for s in plan.episode_specs()}
    for s in plan.episode_specs():
        seeds[s.scenario].append(s.env_seed)
    a, b = seeds.values()
    assert a != b and np.all(np.array(a) > 0)
