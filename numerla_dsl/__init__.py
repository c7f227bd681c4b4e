"""numerla_dsl: the SSC rule language.

Pipeline (each stage its own module): text -> CST with spans (`parser`) -> front-end checks and
lowering (`lower`) -> IR (`ir`) -> compiled SSC function (`compiled`) and Z3 analyses (`analysis`).

    >>> import numerla_dsl
    >>> rs = numerla_dsl.load("rules/crosswalk.ssc")
    >>> rs.decide({"d_car": 40.0, ...}).rule
"""

from __future__ import annotations

from numerla_dsl.diagnostics import Counterexample, Diagnostic, RulesetError

__all__ = ["load", "parse", "Ruleset", "Decision", "RulesetError", "Diagnostic", "Counterexample"]


def __getattr__(name: str):  # lazy: keep `import numerla_dsl` cheap
    if name in ("load", "parse"):
        from numerla_dsl import frontend

        return getattr(frontend, name)
    if name in ("Ruleset", "Decision"):
        from numerla_dsl import compiled

        return getattr(compiled, name)
    raise AttributeError(name)
