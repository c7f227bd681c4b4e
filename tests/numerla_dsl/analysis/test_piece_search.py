"""Witness points in the pieces of a rule's box outside its prefix (`analysis.piece_search`), and
the requirement prefilters beside it (`requirements._misses`, `_allowed_somewhere`).

`find_in_pieces` skips the prefix when it evaluates a point (no prefix rule holds in a piece of
the box difference), so a wrong piece would give a witness where an earlier rule decides: on the
dense bench shape every point it returns is checked exactly against the whole prefix. The
prefilters must decide what the exact computations they stand for decide.
"""

from __future__ import annotations

from fractions import Fraction

import pytest

from numerla_dsl.analysis import bounds, no_mode, ordered_pass, requirements
from numerla_dsl.analysis.empty_predicate import empty_pred
from numerla_dsl.analysis.piece_search import find_in_pieces
from numerla_dsl.analysis.smt import controls_in
from numerla_dsl.frontend import check
from numerla_dsl.interpreter import holds
from numerla_dsl.ir import Const
from runtime.applications.bench.lint_shapes import SHAPES


def _pass(shape: str, n: int) -> ordered_pass.Pass:
    ir, diags = check(SHAPES[shape](n), f"{shape}.ssc")
    assert ir is not None, [d.message for d in diags]
    p = ordered_pass.new_pass(ir, None, 60.0)
    assert no_mode.check(p)[1]
    p.build_boxes(p.space)
    p.status = ["live"] * len(ir.rules)
    return p


@pytest.mark.parametrize("shape,n", [("random", 200), ("enums", 120), ("slabs", 60)])
def test_a_point_of_a_piece_is_one_where_the_rule_decides(shape: str, n: int) -> None:
    p = _pass(shape, n)
    ir = p.ir
    found = witnesses = 0
    for i, rule in enumerate(ir.rules):
        if not p.boxes[i].is_empty():
            point = find_in_pieces(p, i, Const(value=True), p.boxes[i])
            if point is not None:
                found += 1
                assert p.decides_at(i, point), (rule.name, point)
            emp = empty_pred(ir, rule.allow)  # (SSC104's search)
            point = find_in_pieces(p, i, emp, bounds.pred_box(emp, p.boxes[i]))
            if point is not None:
                assert p.decides_at(i, point) and holds(emp, point), (rule.name, point)
            for req in ir.requires:
                names = controls_in(req.constraint)
                broken = requirements.violation(p, req, rule.allow)
                ext, choices = requirements.control_box(p, p.boxes[i], names)
                got = find_in_pieces(p, i, broken, bounds.pred_box(broken, ext), choices)
                if got is not None:
                    witnesses += 1
                    mode = {v.name: got[v.name] for v in ir.mode}
                    assert p.decides_at(i, mode) and holds(broken, got), (rule.name, req.name, got)
        p.go_live(i)
    assert found > n // 4  # (the search is exercised: most rules leave pieces open)
    if shape == "random":
        assert witnesses > 10


@pytest.mark.parametrize("shape,n", [("random", 300), ("enums", 120), ("family", 100)])
def test_requirement_prefilters_decide_as_the_exact_boxes(shape: str, n: int) -> None:
    p = _pass(shape, n)
    ir = p.ir
    missed = 0
    for i, rule in enumerate(ir.rules):
        for req in ir.requires:
            exact = requirements.reach(p, req).intersect(p.boxes[i]).is_empty()
            if requirements._misses(p, req, i):
                missed += 1
                assert exact, (rule.name, req.name)
            ext, _ = requirements.control_box(p, p.space, controls_in(req.constraint))
            fresh = not bounds.pred_box(requirements.violation(p, req, rule.allow), ext).is_empty()
            assert requirements._allowed_somewhere(p, req, rule.allow) == fresh, (rule.name, req.name)
    assert missed or not ir.requires or shape != "random"
