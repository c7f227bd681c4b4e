"""The front end as one call: text or file -> IR and diagnostics, or a compiled `Ruleset`.

`check` never raises: whatever the input, it returns diagnostics. `parse` and `load` raise
`RulesetError` carrying every diagnostic when there is any error.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

from numerla_dsl import ir
from numerla_dsl.deadline import DeadlineExceeded
from numerla_dsl.diagnostics import Code, Diagnostic, RulesetError

if TYPE_CHECKING:  # the compiled function is imported lazily: `check` does not need numpy
    from numerla_dsl.compiled import Ruleset

UNREADABLE = Code(
    "SSC000",
    "error",
    "file cannot be read",
    """
What it finds: a file that cannot be read as a rule file: it does not exist, is a folder, is
larger than 2 MiB, is not a regular file (a FIFO, a device), contains a NUL byte (binary), or is not valid UTF-8 (the diagnostic gives the
line and column of the first bad byte). Also an internal failure of the checker.

Why it matters: nothing in the file can be checked. `numerla lint` exits with 2 for it, like a
usage error, not 1.

Fix: pass the right path; save the file as UTF-8 text.
""",
)

# A hand-written rule file is a few KB; a generated table of 10,000 rules is about 1.3 MB. The limit
# bounds the front end's time and memory (it is linear in the text: about 10 s for the largest file).
MAX_FILE_BYTES = 2 * 1024 * 1024
READ_ERROR = UNREADABLE.code


def _read_error(path: str, message: str, line: int = 1, column: int = 1, notes: list[str] | None = None) -> Diagnostic:
    return Diagnostic(
        code=READ_ERROR,
        severity="error",
        message=message,
        path=path,
        line=line,
        column=column,
        end_line=line,
        end_column=column + 1,
        notes=notes or [],
    )


def _too_large(path: str, what: str = "file") -> Diagnostic:
    return _read_error(path, f"{what} too large (more than {MAX_FILE_BYTES // 1024} KiB; rule files are limited to that)")


def read_source(path: str | os.PathLike[str]) -> tuple[str | None, list[Diagnostic]]:
    """The text of a rule file, or an SSC000 diagnostic saying why it cannot be read as one.

    Only a regular file (or a symlink to one) is read: a FIFO would block and a device (`/dev/zero`)
    never ends, and `st_size` says 0 for both. The file is opened without blocking, checked on
    the open descriptor (no race with a rename), and read up to one byte past the limit, so the
    limit holds for whatever the file is."""
    shown = str(path)
    if shown == "":
        return None, [_read_error("<empty path>", "the empty path names no file")]
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except FileNotFoundError:
        return None, [_read_error(shown, "no such file")]
    except IsADirectoryError:
        return None, [_read_error(shown, "is a directory, not a rule file")]
    except OSError as e:
        return None, [_read_error(shown, f"cannot read the file: {e.strerror or e}")]
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            return None, [_read_error(shown, "is a directory, not a rule file")]
        if not stat.S_ISREG(mode):
            kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(mode) else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode)
                    else "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
            return None, [_read_error(shown, f"is {kind}, not a rule file", notes=["only regular files are linted"])]
        chunks: list[bytes] = []
        left = MAX_FILE_BYTES + 1
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
        if left <= 0:
            return None, [_too_large(shown)]
        data = b"".join(chunks)
    except OSError as e:
        return None, [_read_error(shown, f"cannot read the file: {e.strerror or e}")]
    finally:
        os.close(fd)
    return decode_source(data, shown)


def read_stream(stream: "BinaryIO", path: str) -> tuple[str | None, list[Diagnostic]]:
    """`read_source` for a stream (stdin): read up to one byte past the limit, never more."""
    data = stream.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        return None, [_too_large(path, "input")]
    return decode_source(data, path)


def decode_source(data: bytes, path: str) -> tuple[str | None, list[Diagnostic]]:
    nul = data.find(b"\x00")
    if nul != -1:
        line, col = _position(data, nul)
        return None, [_read_error(path, "binary file: it contains a NUL byte", line, col, ["rule files are UTF-8 text"])]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line, col = _position(data, e.start)
        return None, [
            _read_error(path, f"not valid UTF-8: byte 0x{data[e.start]:02x} cannot be decoded", line, col,
                        ["rule files are UTF-8 text; re-save the file as UTF-8"])
        ]
    if text.startswith("\ufeff"):
        text = text[1:]  # a UTF-8 byte-order mark carries no meaning
    return text, []


def _position(data: bytes, offset: int) -> tuple[int, int]:
    line = data.count(b"\n", 0, offset) + 1
    start = data.rfind(b"\n", 0, offset) + 1
    column = len(data[start:offset].decode("utf-8", errors="replace")) + 1
    return line, column


def check(text: str, path: str | None = None) -> tuple[ir.RulesetIR | None, list[Diagnostic]]:
    """Parse and check `text`; the IR when there are no errors (warnings allowed). Never raises,
    but for `deadline.DeadlineExceeded` when the caller set a deadline (`numerla lint --timeout`)."""
    from numerla_dsl.gc_pause import paused
    from numerla_dsl.lower import lower_module
    from numerla_dsl.parser import parse_module

    try:
        if len(text) > MAX_FILE_BYTES:
            return None, [_read_error(path or "<text>", f"text too large ({len(text)} characters; the limit is {MAX_FILE_BYTES})")]
        if "\x00" in text:
            offset = text.index("\x00")
            line = text.count("\n", 0, offset) + 1
            col = offset - (text.rfind("\n", 0, offset) + 1) + 1
            return None, [_read_error(path or "<text>", "binary input: it contains a NUL character", line, col)]
        with paused():  # (see gc_pause: full collections made the front end superlinear)
            parsed = parse_module(text, path)
            result, diags = lower_module(parsed.module, text, path, parsed.broken_names, parsed.broken_items)
            diags = parsed.diagnostics + diags
            if result is not None:  # the safety model (dynamics, init, hazard): checked, not kept here
                diags += check_safety(parsed.module, result, text, path)[1]
            del parsed  # the CST is freed inside the pause: the collection after it scans only the IR
        if any(d.severity == "error" for d in diags):
            result = None
        return result, sorted(diags, key=Diagnostic.sort_key)
    except RecursionError:
        return None, [_internal(path, "the input is nested too deeply to check")]
    except DeadlineExceeded:  # only under a caller's `deadline.bounded` (lint --timeout): the caller reports it
        raise
    except Exception as e:  # a bug must still not surface as a traceback to a user
        return None, [_internal(path, f"internal error in the front end: {type(e).__name__}: {e}")]


def check_safety(module, ruleset: ir.RulesetIR, text: str, path: str | None):
    """The safety model of a parsed module and its diagnostics (None, [] without safety items)."""
    from numerla_dsl import cst

    if not any(isinstance(item, cst.SAFETY_ITEMS) for item in module.items):
        return None, []  # (without importing the safety model's lowering and IR)
    from numerla_dsl.lower_dynamics import lower_safety

    return lower_safety(module, ruleset, text, path)


def check_with_safety(text: str, path: str | None = None):
    """`check`, plus the safety model (`numerla_dsl.dynamics_ir.SafetyModel`, None without one)."""
    from numerla_dsl.parser import parse_module

    ruleset, diags = check(text, path)
    if ruleset is None:
        return None, None, diags
    model, _ = check_safety(parse_module(text, path).module, ruleset, text, path)
    return ruleset, model, diags


def _internal(path: str | None, message: str) -> Diagnostic:
    return Diagnostic(code=READ_ERROR, severity="error", message=message, path=path,
                      notes=["please report this with the rule file attached"])


def parse_ir(text: str, path: str | None = None) -> ir.RulesetIR:
    result, diags = check(text, path)
    if result is None:
        raise RulesetError(diags)
    return result


def load_ir(path: str | os.PathLike[str]) -> ir.RulesetIR:
    text, diags = read_source(path)
    if text is None:
        raise RulesetError(diags)
    return parse_ir(text, str(path))


def parse(text: str, path: str | None = None) -> "Ruleset":
    """The compiled SSC function of `text`; raises `RulesetError` with every diagnostic."""
    from numerla_dsl.compiled import Ruleset

    return Ruleset.from_ir(parse_ir(text, path))


def load(path: str | os.PathLike[str]) -> "Ruleset":
    """The compiled SSC function of the rule file at `path`; raises `RulesetError`."""
    from numerla_dsl.compiled import Ruleset

    return Ruleset.from_ir(load_ir(path))
