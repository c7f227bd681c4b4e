"""Every name the documentation uses exists: the public API stays what `docs/` and the README say.

Two kinds of reference are read from docs/*.md and README.md: import lines in code blocks
(`from runtime import Monitor, SafetyShield`, `import numerla_dsl`) and dotted names in the text
(`runtime.embedding.monitor.Monitor`, `numerla_dsl.parser.GRAMMAR_VERSION`). Each must import and resolve;
a split or a move that drops one fails here, naming the file and line.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]
PACKAGES = ("numerla_dsl", "runtime")

_FROM = re.compile(r"^\s*from\s+((?:numerla_dsl|runtime)(?:\.\w+)*)\s+import\s+([\w\s,()]+?)\s*(?:#.*)?$")
_IMPORT = re.compile(r"^\s*import\s+((?:numerla_dsl|runtime)(?:\.\w+)*)\b")
_DOTTED = re.compile(r"(?<![\w./-])((?:numerla_dsl|runtime)(?:\.[A-Za-z_]\w*)+)")


def _references() -> list[tuple[str, int, str]]:
    """(file, line, dotted name) for every reference in the docs."""
    out: list[tuple[str, int, str]] = []
    for path in DOCS:
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            where = path.relative_to(ROOT).as_posix()
            m = _FROM.match(line)
            if m:
                for name in m.group(2).replace("(", " ").replace(")", " ").split(","):
                    name = name.split(" as ")[0].strip()
                    if name:
                        out.append((where, n, f"{m.group(1)}.{name}"))
                continue
            m = _IMPORT.match(line)
            if m:
                out.append((where, n, m.group(1)))
                continue
            for m in _DOTTED.finditer(line):
                out.append((where, n, m.group(1).rstrip(".")))
    return out


def _resolve(dotted: str) -> object:
    """Import the longest module prefix of `dotted`, then look the rest up as attributes."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module(".".join(parts[:k]))
        except ModuleNotFoundError as e:
            if e.name is not None and not ".".join(parts[:k]).startswith(e.name):
                raise  # a missing dependency, not a missing module of ours
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr)
        return obj
    raise ModuleNotFoundError(dotted)


REFERENCES = _references()


def test_the_docs_reference_names_at_all() -> None:
    # the reader below must keep finding the references (a format change would make the test vacuous)
    names = {r[2] for r in REFERENCES}
    assert {"runtime.Monitor", "runtime.SafetyShield", "numerla_dsl.load", "runtime.embedding.monitor.Monitor"} <= names


@pytest.mark.parametrize("where,line,name", REFERENCES, ids=[f"{w}:{n}:{d}" for w, n, d in REFERENCES])
def test_every_name_in_the_docs_resolves(where: str, line: int, name: str) -> None:
    try:
        _resolve(name)
    except (ImportError, AttributeError) as e:
        pytest.fail(f"{where}:{line}: `{name}` does not resolve: {type(e).__name__}: {e}")


_PATH = re.compile(r"(?<![\w/.-])((?:numerla_dsl|runtime|tests|examples|rules|docs|editors)/[\w/.-]*\w)")


def test_every_path_in_the_docs_exists() -> None:
    missing, seen = [], 0
    for path in DOCS:
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for m in _PATH.finditer(line):
                rel = m.group(1)
                if "*" in rel or "<" in rel:
                    continue
                seen += 1
                if not (ROOT / rel).exists():
                    missing.append(f"{path.relative_to(ROOT).as_posix()}:{n}: {rel}")
    assert seen > 50  # the reader finds the paths (else the test would pass vacuously)
    assert missing == []
