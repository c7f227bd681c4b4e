"""The JSON schema of the IR (`numerla compile` output), generated from `ir.RulesetIR`.

The shipped file `ruleset.schema.json` is package data; `python -m numerla_dsl.schema` regenerates
it after an IR change (a test fails while it is stale). Rationals are strings "p/q" (format
"fraction"). A file with a safety model (`dynamics`, `init`, `hazard`/`safe`, `invariant`) adds
the optional key `safety_model` (`dynamics_ir.SafetyModel`), which the compiled function ignores.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Any

SCHEMA_PATH = Path(__file__).with_name("ruleset.schema.json")
SCHEMA_ID = "https://numerla.invalid/schema/ruleset.schema.json"


@functools.cache
def compiled_file_model() -> type:
    """`numerla compile`'s document: the ruleset IR plus, optionally, the file's safety model. A
    subclass made here, not a field of `RulesetIR`, so that the IR does not import the model's IR
    (which imports the IR) and the compiled function's IR stays what it was."""
    from pydantic import ConfigDict

    from numerla_dsl import dynamics_ir, ir

    class CompiledFile(ir.RulesetIR):
        model_config = ConfigDict(title="RulesetIR")
        safety_model: dynamics_ir.SafetyModel | None = None

    return CompiledFile


def ruleset_schema() -> dict[str, Any]:
    """The schema as a dict: pydantic's, plus the JSON Schema dialect, an id and the IR version."""
    from numerla_dsl import ir

    # Serialisation mode: the schema of what `numerla compile` prints (rationals as "p/q" strings).
    # It is also stable across pydantic releases, where the validation schema is not (2.14 added
    # "or a number" to every Fraction, since validation accepts numbers too).
    schema = compiled_file_model().model_json_schema(mode="serialization")
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "description": f"A compiled numerla rule file (IR version {ir.IR_VERSION}), as printed by `numerla compile`.",
        **{k: v for k, v in schema.items() if k != "description"},
    }


def schema_text() -> str:
    return json.dumps(ruleset_schema(), indent=2, sort_keys=True) + "\n"


def write_schema(path: Path = SCHEMA_PATH) -> Path:
    from numerla_dsl.atomic_write import atomic_write_text

    atomic_write_text(path, schema_text())
    return path
