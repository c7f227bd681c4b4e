"""The verdicts on the bench's shapes do not change when lint gets faster (issue 20).

`cases/bench_shape_verdicts.json` holds the codes and rules `lint_text` reported on every shape of
`runtime.applications.bench.lint_shapes` at 100 and 300 rules, recorded at commit 2d45c7e (before
this round's front end and analysis speed-ups). Every later version must report the same: in
particular no file that was SSC101 or SSC105 may become clean. (If a generator changes on purpose,
re-record the file from a commit whose verdicts are trusted.)
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from numerla_dsl.lint import LintOptions, lint_text
from runtime.applications.bench.lint_shapes import SHAPES

RECORDED = json.loads((Path(__file__).parent / "cases" / "bench_shape_verdicts.json").read_text(encoding="utf-8"))


@pytest.mark.parametrize("key", sorted(RECORDED))
def test_the_verdicts_on_the_bench_shapes_are_the_recorded_ones(key: str) -> None:
    shape, n = key.rsplit("_", 1)
    found = lint_text(SHAPES[shape](int(n)), f"{key}.ssc", LintOptions(timeout=300.0))
    assert sorted([d.code, d.rule] for d in found) == RECORDED[key]


def test_the_recording_covers_the_codes_that_must_not_vanish() -> None:
    codes = {c for v in RECORDED.values() for c, _ in v}
    assert {"SSC102", "SSC103", "SSC105", "SSC110"} <= codes
