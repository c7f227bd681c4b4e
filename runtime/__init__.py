"""runtime: what a driving agent embeds.

* the runtime monitor and its gymnasium shield (`Monitor`, `SafetyShield`);
* the crosswalk scenario on highway-env (`runtime.crosswalk`, the [sim] extra) and the same task on
  Eclipse SUMO (`runtime.sumo_crosswalk`, the [sumo] extra), registered as `numerla/Crosswalk-v0`
  and `numerla/SumoCrosswalk-v0` with gymnasium as soon as both `runtime` and gymnasium are imported;
* COLA, the conjectural online lookahead adaptation (`runtime.cola`, the [rl] extra), and SSCA
  (`runtime.ssca`).

`import runtime` itself is cheap: the base install (no gymnasium, no torch) has the `Monitor`,
and `numerla lint` (whose CLI lives in `runtime.cli`) never pays for gymnasium.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from typing import Any

__all__ = ["Monitor", "SafetyShield"]


def _register_envs() -> None:
    try:
        from runtime.crosswalk.registration import register_envs
    except ModuleNotFoundError:  # gymnasium without highway-env: no highway crosswalk
        pass
    else:
        register_envs()
    from runtime.sumo_crosswalk.registration import register_envs as register_sumo_envs

    register_sumo_envs()  # a string entry point: SUMO itself loads only in gym.make


class _RegisterAfterGymnasium(importlib.abc.MetaPathFinder):
    """Registers the envs right after gymnasium is first imported (a post-import hook).

    Why not a library: wrapt's `register_post_import_hook` does the same but costs ~30 ms of
    import at every CLI start; gymnasium >= 1.0 no longer loads env plugins from entry points.
    """

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name != "gymnasium" or name in sys.modules:
            return None
        # Ask the other finders. The hook stays installed until gymnasium is really executed: a
        # bare `importlib.util.find_spec("gymnasium")` (numerla_dsl.extras.require) also lands here.
        spec = next((s for f in sys.meta_path if f is not self and hasattr(f, "find_spec")
                     for s in [f.find_spec(name, path, target)] if s is not None), None)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_then_register(module: Any) -> None:
            exec_module(module)
            if self in sys.meta_path:
                sys.meta_path.remove(self)
            _register_envs()

        spec.loader.exec_module = exec_then_register  # type: ignore[method-assign]
        return spec


if "gymnasium" in sys.modules:
    _register_envs()
else:
    sys.meta_path.insert(0, _RegisterAfterGymnasium())


def __getattr__(name: str) -> Any:  # lazy: numpy, gymnasium and torch load only when used
    from numerla_dsl.extras import missing_extra

    try:
        if name == "Monitor":
            from runtime.monitor import Monitor

            return Monitor
        if name == "SafetyShield":
            from runtime.shield import SafetyShield

            return SafetyShield
    except ModuleNotFoundError as e:
        message = missing_extra(e)
        if message is None:
            raise
        raise ModuleNotFoundError(f"runtime.{name}: {message}", name=e.name) from None
    raise AttributeError(name)
