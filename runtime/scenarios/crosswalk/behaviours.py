"""The pedestrian mode registry: how a pedestrian decides to start crossing, and how it walks.

A behaviour is the latent mode `z` of the crosswalk task. The environment asks the behaviour in
force, once per decision step (10 Hz) while the pedestrian still waits at the kerb, for the
probability that it starts walking during that step given the current signal light (`"red"`,
`"yellow"` or `"green"`). The same numbers are the likelihood model the belief over modes may use:
the start is a Bernoulli draw per step with `start_probability(light)`.

Once started, a pedestrian walks perpendicular to the road at `walking_speed` (reached at once)
until it reaches the far kerb, whatever the light. `start_side` says which kerb it waits at:
`"near"` is the kerb on the car's side of the road (the car's lane is the first one it enters),
`"far"` the opposite kerb (it crosses the oncoming lane first). `kerb_offset` is how far behind
that kerb it waits (default 1 m); it walks that far, the road and 1 m of the opposite sidewalk.

Add a behaviour without touching the environment::

    from runtime.scenarios.crosswalk.behaviours import Behaviour, register_behaviour
    register_behaviour(Behaviour("runner", "starts at a random time and runs",
                                 {"red": 0.05, "yellow": 0.05, "green": 0.05}, walking_speed=3.0))
    env = gymnasium.make("numerla/Crosswalk-v0", config={"behaviour": "runner"})
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal, Mapping

LIGHTS: tuple[str, ...] = ("red", "yellow", "green")
"""The colours of the pedestrian signal light, in the order of the observation codes 0, 1, 2."""

StartSide = Literal["near", "far"]

WALKING_SPEED = 1.4
"""Default walking speed [m/s], a typical adult pace."""

JAYWALK_START_PROBABILITY = 0.03
"""Per-step (0.1 s) hazard of a jaywalker starting, whatever the light: the start time is
geometric with mean 1/0.03 = 33 steps (3.3 s); about 37% start within the first 1.5 s."""

KERB_OFFSET = 1.0
"""Default distance [m] behind the kerb at which a pedestrian waits (and beyond the far kerb at
which it stops)."""

MAX_KERB_OFFSET = 10.0
"""[m] a pedestrian further back is not waiting to cross here."""

YELLOW_START_PROBABILITY = 0.1
"""Per-step (0.1 s) probability that a well-behaved pedestrian starts on yellow (the paper's 0.1)."""


@dataclass(frozen=True, eq=False)  # identity semantics: usable as a dict key, compared by object
class Behaviour:
    """One pedestrian mode. Subclass and override `start_probability` for a light-independent or
    stateful model; the environment only ever calls `start_probability` and reads the fields."""

    name: str
    description: str
    start_probabilities: Mapping[str, float]
    walking_speed: float = WALKING_SPEED
    start_side: StartSide = "near"
    extra: Mapping[str, object] = field(default_factory=dict)  # free-form, for later modes
    kerb_offset: float = KERB_OFFSET  # [m] behind its kerb while it waits

    def __post_init__(self) -> None:
        if not self.name.isidentifier():
            raise ValueError(f"behaviour name {self.name!r} must be an identifier")
        missing = [light for light in LIGHTS if light not in self.start_probabilities]
        if missing:
            raise ValueError(f"behaviour {self.name!r}: no start probability for {missing}")
        for light, p in self.start_probabilities.items():
            if light not in LIGHTS:
                raise ValueError(f"behaviour {self.name!r}: unknown light {light!r}; lights are {LIGHTS}")
            if not 0.0 <= float(p) <= 1.0:
                raise ValueError(f"behaviour {self.name!r}: start probability on {light} is {p}, not in [0, 1]")
        if not self.walking_speed > 0:
            raise ValueError(f"behaviour {self.name!r}: walking_speed must be > 0, got {self.walking_speed}")
        if self.start_side not in ("near", "far"):
            raise ValueError(f"behaviour {self.name!r}: start_side must be 'near' or 'far'")
        if not (isinstance(self.kerb_offset, (int, float)) and 0.0 <= self.kerb_offset <= MAX_KERB_OFFSET):
            raise ValueError(
                f"behaviour {self.name!r}: kerb_offset must be a number in [0, {MAX_KERB_OFFSET}] m, "
                f"got {self.kerb_offset!r}"
            )
        object.__setattr__(self, "kerb_offset", float(self.kerb_offset))
        object.__setattr__(self, "start_probabilities", MappingProxyType(dict(self.start_probabilities)))

    def __deepcopy__(self, memo: dict) -> "Behaviour":
        return self  # immutable: a copied env (lookahead snapshot) shares its behaviours

    def __copy__(self) -> "Behaviour":
        return self

    def start_probability(self, light: str) -> float:
        """Probability that a waiting pedestrian starts walking during one 0.1 s decision step."""
        return float(self.start_probabilities[light])


WELL_BEHAVED = Behaviour(
    "well_behaved",
    "stays on red; on yellow starts with probability 0.1 per step; on green starts at once",
    {"red": 0.0, "yellow": YELLOW_START_PROBABILITY, "green": 1.0},
)

JAYWALKING = Behaviour(
    "jaywalking",
    f"starts at a random time whatever the light: probability {JAYWALK_START_PROBABILITY} per step",
    {light: JAYWALK_START_PROBABILITY for light in LIGHTS},
)

KNOWN_MODES: tuple[str, ...] = ("well_behaved", "jaywalking")
"""The paper's modes: the meta-policy is trained on them and D_z collected for them. A behaviour
registered later (a test's, SSCA's runner) is new to those, so defaults never pick it up."""

BEHAVIOURS: dict[str, Behaviour] = {}
"""name -> Behaviour, in registration order (the default order of a mode chain's matrix)."""


def register_behaviour(behaviour: Behaviour, *, replace: bool = False) -> Behaviour:
    """Add a behaviour to the registry; `replace=True` redefines an existing name."""
    if not isinstance(behaviour, Behaviour):
        raise TypeError(f"expected a Behaviour, got {type(behaviour).__name__}")
    if behaviour.name in BEHAVIOURS and not replace:
        raise ValueError(f"behaviour {behaviour.name!r} is already registered (pass replace=True)")
    BEHAVIOURS[behaviour.name] = behaviour
    return behaviour


def get_behaviour(name: str) -> Behaviour:
    """The registered behaviour called `name`; a ValueError lists the known names otherwise."""
    try:
        return BEHAVIOURS[name]
    except KeyError:
        known = ", ".join(BEHAVIOURS) or "none"
        raise ValueError(f"unknown behaviour {name!r}; registered: {known}") from None


register_behaviour(WELL_BEHAVED)
register_behaviour(JAYWALKING)
