"""The crosswalk reward, shared by both simulators' envs (highway-env and SUMO) so they score alike."""

from __future__ import annotations

from runtime.scenarios.crosswalk import scene


def fill_reward_terms(terms: dict[str, float], weights: tuple[float, float, float, float], speed: float,
                      d_after: float, d0: float, collision: bool, arrived: bool) -> float:
    """Write the four reward terms into `terms` (speed, remaining distance, collision, arrival) and
    return their sum; `weights` is (speed, distance, collision, arrival), `d0` the initial distance."""
    ws, wd, wc, wa = weights
    terms["speed"] = ws * speed / scene.CAR_MAX_SPEED
    terms["distance"] = -wd * max(d_after, 0.0) / d0
    terms["collision"] = wc if collision else 0.0
    terms["arrival"] = wa if arrived else 0.0
    return terms["speed"] + terms["distance"] + terms["collision"] + terms["arrival"]
