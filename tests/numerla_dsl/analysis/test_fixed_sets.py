"""SSC110's fixed sets are planned once per distinct allowed set (`first_match_trap._fixed_sets`):
the same sets, rule by rule, as planning every rule's set on its own."""

from __future__ import annotations

import numpy as np
import pytest

from numerla_dsl.analysis.first_match_trap import _fixed, _fixed_sets
from numerla_dsl.compiled.guards import _Compiler
from numerla_dsl.compiled.plans import _plan_allow
from numerla_dsl.frontend import check
from runtime.applications.bench.lint_shapes import SHAPES


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is b
    return a.keys() == b.keys() and all(
        np.array_equal(a[k], b[k]) if isinstance(a[k], np.ndarray) else a[k] == b[k] for k in a)


@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_fixed_sets_equal_one_plan_per_rule(shape: str) -> None:
    ir, _ = check(SHAPES[shape](150), f"{shape}.ssc")
    comp = _Compiler(ir)
    each = [_fixed(_plan_allow(comp, r.allow, r.name)) for r in ir.rules]
    shared = _fixed_sets(ir, lambda: 1.0)
    assert len(shared) == len(each) and all(_same(a, b) for a, b in zip(shared, each))
    assert any(s is not None for s in shared)
