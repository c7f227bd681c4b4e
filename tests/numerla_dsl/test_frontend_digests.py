"""The front end's output, pinned: the IR (serialised), the safety model and the diagnostics of
every shipped rule file, of the bench shapes, of random files and of seeded mutations of all of
them (misspelt names, out-of-range numbers, dropped tokens, swapped operators) equal what the
front end gave before its speed-ups (issue 20, recorded at 44c4440).

Each case is one sha256 in `frontend_digests.json`; a mismatch names the cases. After an intended
change of the IR or of a message, regenerate with
`NUMERLA_UPDATE_GOLDEN=1 pytest tests/numerla_dsl/test_frontend_digests.py` and review the diff of
`test_golden.py`'s renderings and of `numerla compile` on a few files.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import re
from pathlib import Path

import pytest

from pydantic import BaseModel

from numerla_dsl import ir
from numerla_dsl.frontend import check, check_safety
from numerla_dsl.parser import parse_module

ROOT = Path(__file__).resolve().parents[2]
DIGESTS = Path(__file__).with_name("frontend_digests.json")
UPDATE = os.environ.get("NUMERLA_UPDATE_GOLDEN") == "1"
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*|\d+(?:\.\d+)?|<=|>=|==|!=|[<>+\-*/^(){}\[\],:=]")
_SWAP = {"<": ">=", "<=": "==", ">": "<", ">=": "!=", "==": "<=", "!=": ">", "+": "*", "*": "/", "-": "+"}


def _mutations(text: str, seed: int, n: int) -> list[str]:
    """`n` seeded one-token mutations of `text`."""
    rng = random.Random(seed)
    toks = list(_TOKEN.finditer(text))
    out = []
    for _ in range(n if toks else 0):
        m = rng.choice(toks)
        word = m.group()
        kind = rng.randrange(4)
        if kind == 0:
            new = word + "q" if word[0].isalpha() else word + "9" * 60  # undefined name / too many digits
        elif kind == 1:
            new = "1e99" if word[0].isdigit() else "-7777"
        elif kind == 2:
            new = ""
        else:
            new = _SWAP.get(word, word[::-1])
        out.append(text[: m.start()] + new + text[m.end():])
    return out


def _cases() -> dict[str, str]:
    from numerla_dsl.random_rules import generate, poly_generate
    from runtime.applications.bench.lint_shapes import SHAPES

    cases: dict[str, str] = {}
    files = sorted(p for p in ROOT.rglob("*.ssc") if ".git" not in p.parts)
    for path in files:
        rel = path.relative_to(ROOT).as_posix()
        text = path.read_text(encoding="utf-8", errors="replace")
        cases[rel] = text
        for k, mutated in enumerate(_mutations(text, hash_seed(rel), 6)):
            cases[f"{rel}~{k}"] = mutated
    for name, make in sorted(SHAPES.items()):
        text = make(150)
        cases[f"shape:{name}"] = text
        for k, mutated in enumerate(_mutations(text, hash_seed(name), 4)):
            cases[f"shape:{name}~{k}"] = mutated
    for seed in range(6):
        cases[f"generate:{seed}"] = generate(30, seed)
        cases[f"poly:{seed}"] = poly_generate(20, seed)
        for k, mutated in enumerate(_mutations(cases[f"poly:{seed}"], seed, 3)):
            cases[f"poly:{seed}~{k}"] = mutated
    return cases


def hash_seed(name: str) -> int:
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:4], "big")


def _digest(text: str, name: str) -> str:
    result, diags = check(text, name)
    doc: dict = {"diagnostics": [json.loads(d.model_dump_json()) for d in diags]}
    if result is not None:
        doc["ir"] = json.loads(result.model_dump_json())
        model, _ = check_safety(parse_module(text, name).module, result, text, name)
        if model is not None:
            doc["safety"] = json.loads(model.model_dump_json())
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def test_the_front_end_gives_what_it_gave_before() -> None:
    got = {name: _digest(text, name) for name, text in _cases().items()}
    if UPDATE or not DIGESTS.exists():
        DIGESTS.write_text(json.dumps(got, indent=0, sort_keys=True) + "\n", encoding="utf-8")
        if not UPDATE:
            pytest.fail(f"wrote the missing {DIGESTS.name}; review and commit it")
    want = json.loads(DIGESTS.read_text(encoding="utf-8"))
    assert sorted(got) == sorted(want), "the corpus changed: regenerate the digests at the reference commit"
    differ = [name for name in want if got[name] != want[name]]
    assert differ == [], f"{len(differ)} of {len(want)} cases differ: {differ[:20]}"


def _nodes(value):
    if isinstance(value, BaseModel):
        yield value
        for name in type(value).model_fields:
            yield from _nodes(getattr(value, name))
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _nodes(v)
    elif isinstance(value, dict):
        for v in value.values():
            yield from _nodes(v)


def test_the_ir_of_every_case_is_valid_under_its_own_schema() -> None:
    # Every node of the IR passes pydantic's strict validation of its own fields (right types:
    # Fractions, not ints or floats; lists, not tuples; known literals) and equals the result,
    # and the JSON reads back to the same IR.
    for name, text in _cases().items():
        result, _ = check(text, name)
        if result is None:
            continue
        for node in _nodes(result):
            cls = type(node)
            again = cls.model_validate({k: getattr(node, k) for k in cls.model_fields}, strict=True)
            assert again == node, (name, node)
        assert ir.RulesetIR.model_validate_json(result.model_dump_json()) == result, name
