"""Pedestrian modes that the shipped crosswalk rules did not anticipate (the SSCA experiment).

Registered through the crosswalk's own registry (`register_behaviour`), so the environment is
untouched.

`runner` waits RUNNER_KERB_OFFSET = 4 m back from the near kerb (at a shop front or a bus shelter,
not at the kerb as the shipped rules assume) and, at a random time whatever the light, runs across
at 4 m/s. Both facts are outside the shipped mode space: its `d_ped` reads 8 + 4 + 1 = 13 m while
it waits (the rule file declares `d_ped` in [-1, 10]) and its `v_ped` 4 m/s while it runs (declared
up to 1.4). So the monitor reports the very first step it senses the runner (15 m before the
crossing) out of space and applies the fallback (full brake). The shipped approach keeps every
sensed state stoppable (the `free_k` rules), so that brake is always in time: the fallback is
safe, and slow, as it waits for a runner who may start any time.

Why these numbers: from 4 m back at 4 m/s the runner needs (4 + 0.7) / 4 = 1.175 s to reach the
car's lane, a walker from the kerb (1 m back, 1.4 m/s) 1.21 s, and the shipped `commit` rule clears
the crossing within 1.15 s. So whether the shipped decisions stay safe for this mode is a real
question with a positive answer that SSCA has to find from its own rollouts, not from the author.
(The previous design, a 5 m/s runner waiting at the kerb, was only visible once it ran, when the
`commit` rule had already sent the car into the crossing: 41 of its 44 collisions under the
fallback were unavoidable at the first flagged step, so no rule adaptation could reach 0.)
"""

from __future__ import annotations

from runtime.scenarios.crosswalk.behaviours import BEHAVIOURS, LIGHTS, Behaviour, register_behaviour

RUNNER_SPEED = 4.0
"""[m/s] a run (an adult walks at 1.4; the shipped rules declare pedestrian speeds up to 1.4)."""

RUNNER_KERB_OFFSET = 4.0
"""[m] behind the near kerb while it waits (the shipped rules' pedestrians wait 1 m back)."""

RUNNER_START_PROBABILITY = 0.03
"""Per-step (0.1 s) hazard of starting, whatever the light, like the jaywalker's."""

def _running_behaviour(name: str, kerb_offset: float) -> Behaviour:
    """A pedestrian who waits `kerb_offset` m back, starts at random whatever the light and runs."""
    return Behaviour(
        name,
        f"waits {kerb_offset:g} m back from the kerb, starts at a random time whatever the light "
        f"(probability {RUNNER_START_PROBABILITY} per step) and runs across at {RUNNER_SPEED:g} m/s",
        {light: RUNNER_START_PROBABILITY for light in LIGHTS},
        walking_speed=RUNNER_SPEED,
        kerb_offset=kerb_offset,
    )


RUNNER = _running_behaviour("runner", RUNNER_KERB_OFFSET)

SPRINTER_KERB_OFFSET = 2.0
"""[m] behind the near kerb while it waits: half the runner's distance, so it reaches the lane sooner."""

SPRINTER = _running_behaviour("sprinter", SPRINTER_KERB_OFFSET)
"""The mode that needs a new judgment. Like the runner it is out of space at first sight (`d_ped`
reads 8 + 2 + 1 = 11 m while it waits), but it reaches the car's lane (2 + 0.7) / 4 = 0.675 s
after it starts, well inside the 1.15 s in which the shipped `commit` rule clears the crossing.
So `commit`'s safety argument does not cover it: the shipped rules with the ranges widened to take
it in (widen-only) commit past a waiting sprinter and collide when it starts. SSCA must judge the
commit cell anew (its rollouts see the collisions) and keep the car stoppable there."""

NOVEL_BEHAVIOURS: tuple[Behaviour, ...] = (RUNNER, SPRINTER)


def register_novel_behaviours() -> None:
    """Add the novel modes to the registry (idempotent: a second call changes nothing)."""
    for behaviour in NOVEL_BEHAVIOURS:
        if BEHAVIOURS.get(behaviour.name) != behaviour:
            register_behaviour(behaviour, replace=True)
