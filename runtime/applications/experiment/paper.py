"""The collision rates the NUMERLA paper reports (arXiv 2309.02328, CARLA 0.9.4, 1000 episodes).

Tables "Collision Rates for Well-Behaved Walking" and "Collision Rates for Jaywalking".
"""

from __future__ import annotations

PAPER_COLLISION_RATES: dict[str, dict[str, dict[int, float]]] = {
    "well_behaved": {
        "rl": {25: 0.251, 35: 0.303, 15: 0.718},
        "cola": {25: 0.091, 35: 0.113, 15: 0.201},
        "numerla": {25: 0.000, 35: 0.0004, 15: 0.000},
    },
    "jaywalking": {
        "rl": {25: 0.350, 35: 0.341, 15: 0.438},
        "cola": {25: 0.156, 35: 0.154, 15: 0.190},
        "numerla": {25: 0.000, 35: 0.0003, 15: 0.000},
    },
}


def paper_json() -> dict[str, dict[str, dict[str, float]]]:
    """The table as JSON-ready nested dicts (task keys as strings)."""
    return {
        scenario: {method: {str(task): rate for task, rate in rates.items()} for method, rates in by_method.items()}
        for scenario, by_method in PAPER_COLLISION_RATES.items()
    }
