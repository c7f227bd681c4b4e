"""`numerla compile FILE --target c|onnx -o OUT`: write a target's files, or the diagnostics.

Exit codes (the compile command's contract): 0 written, 1 the rule file cannot be expressed in the
target (SSC04x diagnostics, rendered like lint's), 2 a usage error (unknown target, no -o, a
missing onnx package).
"""

from __future__ import annotations

import sys
from pathlib import Path

from numerla_dsl import ir as I

TARGETS = ("json", "c", "onnx")


def compile_target(ir: I.RulesetIR, text: str, path: str, target: str, output: str | None, prefix: str | None) -> int:
    from numerla_dsl.compiled import Ruleset
    from numerla_dsl.lint import FileResult
    from numerla_dsl.render import render_text
    from numerla_dsl.target import TargetError

    if target not in TARGETS:
        sys.stderr.write(f"error: unknown target {target!r}; choose one of {', '.join(TARGETS)}\n")
        return 2
    if not output:
        what = "a folder for the .h and .c" if target == "c" else "the .onnx file to write"
        sys.stderr.write(f"error: --target {target} needs -o OUT ({what})\n")
        return 2
    rs = Ruleset.from_ir(ir)
    try:
        if target == "c":
            from numerla_dsl.target.c import generate
            from numerla_dsl.target.c_build import write

            h, c = write(generate(rs, prefix, path), output)
            sys.stdout.write(f"wrote {h} and {c}\n")
        else:
            from numerla_dsl.target.onnx_graph import OnnxMissing, save

            try:
                save(rs, Path(output), path)
            except OnnxMissing as exc:
                sys.stderr.write(f"error: {exc}\n")
                return 2
            sys.stdout.write(f"wrote {output}\n")
    except TargetError as exc:
        sys.stderr.write(render_text([FileResult(path, text, exc.diagnostics)]))
        return 1
    except OSError as exc:  # a device, a FIFO, a read-only file, a full disk (numerla_dsl.atomic_write)
        sys.stderr.write(f"error: {exc.filename or output}: not written: {exc.strerror or exc}\n")
        return 2
    return 0
