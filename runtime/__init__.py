"""runtime: what a driving agent embeds.

* the runtime monitor and its gymnasium shield (`Monitor`, `SafetyShield`);
* the crosswalk scenario on highway-env (`runtime.scenarios.crosswalk`, the [sim] extra) and the same task on
  Eclipse SUMO (`runtime.scenarios.sumo_crosswalk`, the [sumo] extra), registered as `numerla/Crosswalk-v0`
  and `numerla/SumoCrosswalk-v0` with gymnasium as soon as both `runtime` and gymnasium are imported;
* COLA, the conjectural online lookahead adaptation (`runtime.learning.cola`, the [rl] extra), and SSCA
  (`runtime.synthesis.ssca`).

`import runtime` itself is cheap: the base install (no gymnasium, no torch) has the `Monitor`,
and `numerla lint` (whose CLI lives in `runtime.applications.cli`) never pays for gymnasium.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys
from typing import Any

__all__ = ["Monitor", "SafetyShield"]


def _register_envs() -> None:
    try:
        from runtime.scenarios.crosswalk.registration import register_envs
    except ModuleNotFoundError:  # gymnasium without highway-env: no highway crosswalk
        pass
    else:
        register_envs()
    from runtime.scenarios.sumo_crosswalk.registration import register_envs as register_sumo_envs

    register_sumo_envs()  # a string entry point: SUMO itself loads only in gym.make


class _RegisterAfterGymnasium(importlib.abc.MetaPathFinder):
    """Registers the envs right after gymnasium is first imported (a post-import hook).

    Why not a library: wrapt's `register_post_import_hook` does the same but costs ~30 ms of
    import at every CLI start; gymnasium >= 1.0 no longer loads env plugins from entry points.
    """

    registers_envs_after_gymnasium = True  # marks every copy of this hook (see find_spec)

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name != "gymnasium" or name in sys.modules:
            return None
        # Ask the other finders. The hook stays installed until gymnasium is really executed: a
        # bare `importlib.util.find_spec("gymnasium")` (numerla_dsl.extras.require) also lands here.
        # Other copies of the hook are skipped too: when `runtime` is executed twice (coverage.py's
        # `--cov=runtime...` does), two hooks asking each other would recurse without end.
        spec = next((s for f in sys.meta_path
                     if not getattr(f, "registers_envs_after_gymnasium", False) and hasattr(f, "find_spec")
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


# Where each module of `runtime/` lived before the architecture's packages (docs/architecture.md).
# `import runtime.monitor` and the like keep working, as the same module objects (an alias, not a
# copy): scripts and installed console entry points written against the old paths still run.
_MOVED = {name: group for group, names in {
    "embedding": ("monitor", "shield", "audit", "replay", "highway_features"),
    "scenarios": ("crosswalk", "sumo_crosswalk", "envs"),
    "learning": ("cola", "agent"),
    "synthesis": ("ssca",),
    "applications": ("cli", "experiment", "bench", "conform", "mutation"),
}.items() for name in names}


class _MovedModules(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """`runtime.<old>...` -> `runtime.<group>.<old>...`: the import returns the moved module."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        parts = name.split(".")
        if len(parts) < 2 or parts[0] != "runtime" or parts[1] not in _MOVED:
            return None
        real = importlib.util.find_spec(self._new_name(name))
        if real is None:
            return None
        return importlib.util.spec_from_loader(name, self, origin=real.origin,
                                               is_package=real.submodule_search_locations is not None)

    @staticmethod
    def _new_name(name: str) -> str:
        parts = name.split(".")
        return ".".join(["runtime", _MOVED[parts[1]], *parts[1:]])

    def create_module(self, spec: Any) -> None:
        return None  # a placeholder; exec_module puts the real module in its place

    def exec_module(self, module: Any) -> None:
        real = importlib.import_module(self._new_name(module.__name__))
        sys.modules[module.__name__] = real  # the import system returns what sys.modules holds

    # for `python -m runtime.<old>` (runpy asks the loader for the code to run as __main__)
    def get_code(self, name: str) -> Any:
        spec = importlib.util.find_spec(self._new_name(name))
        return spec.loader.get_code(spec.name)  # type: ignore[union-attr]


sys.meta_path.insert(0, _MovedModules())  # before any editable-install finder of an older tree


def __getattr__(name: str) -> Any:  # lazy: numpy, gymnasium and torch load only when used
    from numerla_dsl.extras import missing_extra

    try:
        if name == "Monitor":
            from runtime.embedding.monitor import Monitor

            return Monitor
        if name == "SafetyShield":
            from runtime.embedding.shield import SafetyShield

            return SafetyShield
    except ModuleNotFoundError as e:
        message = missing_extra(e)
        if message is None:
            raise
        raise ModuleNotFoundError(f"runtime.{name}: {message}", name=e.name) from None
    raise AttributeError(name)
