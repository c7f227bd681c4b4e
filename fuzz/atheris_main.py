"""The atheris entry point of one target (a child process of `python -m fuzz`):
`python -m fuzz.atheris_main TARGET [libFuzzer args: corpus folders, -max_total_time=S, ...]`."""

from __future__ import annotations

import sys

import atheris

# numpy, z3, lark and pydantic are not instrumented (their coverage says nothing about ours)
import lark  # noqa: F401
import numpy  # noqa: F401
import pydantic  # noqa: F401
import z3  # noqa: F401

with atheris.instrument_imports(include=["numerla_dsl", "runtime"]):
    import numerla_dsl.analysis  # noqa: F401
    import numerla_dsl.compiled  # noqa: F401
    import numerla_dsl.formatter  # noqa: F401
    import numerla_dsl.frontend  # noqa: F401
    import runtime.embedding.monitor  # noqa: F401

from fuzz.targets import TARGETS  # noqa: E402


def main() -> None:
    target = TARGETS[sys.argv[1]]
    atheris.Setup([sys.argv[0], *sys.argv[2:]], target)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
