"""Pedestrian modes that the shipped crosswalk rules did not anticipate (the SSCA experiment).

Registered through the crosswalk's own registry (`register_behaviour`), so the environment is
untouched. `runner` crosses at a run, faster than the pedestrian-speed range the shipped rule file
declares, so its running modes are outside the shipped mode space: the monitor reports them
out-of-space, which is what triggers SSCA.
"""

from __future__ import annotations

from runtime.crosswalk.behaviours import BEHAVIOURS, LIGHTS, Behaviour, register_behaviour

RUNNER_SPEED = 5.0
"""[m/s] a run (the shipped rules declare pedestrian speeds up to 3 m/s; an adult walks at 1.4)."""

RUNNER_START_PROBABILITY = 0.03
"""Per-step (0.1 s) hazard of starting, whatever the light, like the jaywalker's."""

RUNNER = Behaviour(
    "runner",
    f"starts at a random time whatever the light (probability {RUNNER_START_PROBABILITY} per step) "
    f"and runs across at {RUNNER_SPEED} m/s",
    {light: RUNNER_START_PROBABILITY for light in LIGHTS},
    walking_speed=RUNNER_SPEED,
)

NOVEL_BEHAVIOURS: tuple[Behaviour, ...] = (RUNNER,)


def register_novel_behaviours() -> None:
    """Add the novel modes to the registry (idempotent: a second call changes nothing)."""
    for behaviour in NOVEL_BEHAVIOURS:
        if BEHAVIOURS.get(behaviour.name) != behaviour:
            register_behaviour(behaviour, replace=True)
