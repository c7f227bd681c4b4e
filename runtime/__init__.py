"""runtime: what a driving agent embeds.

* the crosswalk scenario on highway-env (`runtime.crosswalk`), registered as `numerla/Crosswalk-v0`
  on import;
* the runtime monitor and its gymnasium shield (`Monitor`, `SafetyShield`);
* COLA, the conjectural online lookahead adaptation (`runtime.cola`), and SSCA (`runtime.ssca`).
"""

from __future__ import annotations

from runtime.crosswalk.registration import register_envs

register_envs()

__all__ = ["Monitor", "SafetyShield"]


def __getattr__(name: str):  # lazy: torch and highway-env load only when used
    if name == "Monitor":
        from runtime.monitor import Monitor

        return Monitor
    if name == "SafetyShield":
        from runtime.shield import SafetyShield

        return SafetyShield
    raise AttributeError(name)
