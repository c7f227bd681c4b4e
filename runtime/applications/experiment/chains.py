"""Non-stationary scenarios: the pedestrian's mode follows a Markov chain p_z within an episode.

The paper's title setting. A chain scenario runs the env's own `mode_chain` (see
`runtime.scenarios.crosswalk.env`): after every decision step the next mode is drawn from the row of the mode
in force. The agents that keep a belief (COLA, NUMERLA) are given the same p_z, so the belief
predicts through it and forecasts b_{t+1..t+K} with it (`runtime.learning.cola.belief.Belief.forecast`).

Presets (`--mode-chain NAME`): a switch probability of 0.03 per 0.1 s step (a mean dwell of 3.3 s,
about one switch in a typical 3-8 s episode), starting from either known mode. A custom chain is
`--mode-chain "0.95,0.05;0.1,0.9"` (rows over `KNOWN_MODES`, the first mode initial) or with an
initial mode: `"0.95,0.05;0.1,0.9@jaywalking"`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from runtime.scenarios.crosswalk.behaviours import KNOWN_MODES


@dataclass(frozen=True)
class ModeChain:
    name: str  # the scenario label in tables and files
    initial: str  # the mode in force at reset
    matrix: tuple[tuple[float, ...], ...]  # row-stochastic over `modes`
    modes: tuple[str, ...] = KNOWN_MODES

    def __post_init__(self) -> None:
        m = np.asarray(self.matrix, dtype=float)
        n = len(self.modes)
        if m.shape != (n, n):
            raise ValueError(f"a mode chain over {list(self.modes)} needs a {n}x{n} matrix, got shape {m.shape}")
        if (m < 0).any() or not np.allclose(m.sum(axis=1), 1.0, atol=1e-9):
            raise ValueError("mode chain rows must be probability vectors (non-negative, summing to 1)")
        if self.initial not in self.modes:
            raise ValueError(f"initial mode {self.initial!r} is not one of {list(self.modes)}")

    @property
    def array(self) -> np.ndarray:
        return np.asarray(self.matrix, dtype=float)

    def env_config(self) -> dict:
        """The env's config keys for this chain (its `behaviour` is the initial mode)."""
        return {"mode_chain": [list(r) for r in self.matrix], "behaviours": list(self.modes)}


def _switch(p: float) -> tuple[tuple[float, ...], ...]:
    return ((1.0 - p, p), (p, 1.0 - p))


PRESETS: dict[str, ModeChain] = {
    c.name: c
    for c in (
        ModeChain("switch_from_wb", "well_behaved", _switch(0.03)),
        ModeChain("switch_from_jw", "jaywalking", _switch(0.03)),
    )
}


def parse_chain(text: str) -> ModeChain:
    """A preset name, or "a,b;c,d[@initial]" (rows over KNOWN_MODES). ValueError says what is wrong."""
    text = text.strip()
    if text in PRESETS:
        return PRESETS[text]
    if ";" not in text and "," not in text:
        raise ValueError(f"unknown mode chain {text!r}; presets: {', '.join(PRESETS)}, or a matrix 'a,b;c,d[@initial]'")
    body, _, initial = text.partition("@")
    try:
        rows = tuple(tuple(float(x) for x in row.split(",")) for row in body.split(";"))
    except ValueError:
        raise ValueError(f"mode chain matrix {body!r}: rows are ';'-separated, entries ','-separated numbers") from None
    return ModeChain("chain", initial.strip() or KNOWN_MODES[0], rows)


def scenario_chain(scenario: str, chains: dict[str, ModeChain] | None = None) -> ModeChain | None:
    """The chain a scenario label names (None for a stationary scenario)."""
    return (chains or PRESETS).get(scenario)
