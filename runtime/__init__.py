"""runtime: what a driving agent embeds.

* the crosswalk scenario on highway-env (`runtime.crosswalk`), registered as `numerla/Crosswalk-v0`
  on import, and the same task on Eclipse SUMO (`runtime.sumo_crosswalk`, `numerla/SumoCrosswalk-v0`);
* the runtime monitor and its gymnasium shield (`Monitor`, `SafetyShield`);
* COLA, the conjectural online lookahead adaptation (`runtime.cola`), and SSCA (`runtime.ssca`).
"""

from __future__ import annotations

from runtime.crosswalk.registration import register_envs
from runtime.sumo_crosswalk.registration import register_envs as register_sumo_envs

register_envs()
register_sumo_envs()

__all__ = ["Monitor", "SafetyShield"]


def __getattr__(name: str):  # lazy: torch and highway-env load only when used
    if name == "Monitor":
        from runtime.monitor import Monitor

        return Monitor
    if name == "SafetyShield":
        from runtime.shield import SafetyShield

        return SafetyShield
    raise AttributeError(name)
