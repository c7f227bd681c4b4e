"""`numerla diff`: the Z3 equivalence check between two rule files (analysis/equivalence.py)."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from numerla_dsl.analysis.equivalence import Incomparable, diff
from numerla_dsl.compiled import Ruleset
from numerla_dsl.frontend import parse_ir
from tests.strategies import rulesets

ROOT = Path(__file__).resolve().parents[3]
HERE = Path(__file__).parent
SMALL = """ruleset s
mode { x : real [0, 10]  light : {red, green} }
action a : {1, 0, -1}
rule r1: when x < 5 and light == red allow a <= 0
rule r2: when x < 8 allow a >= %s
otherwise allow *
fallback a = -1
"""


def _allows(rs: Ruleset, mode: dict, action: dict) -> bool:
    d = rs.decide(mode)
    return all(rs.allows(d, k, v) for k, v in action.items())


def test_identical_and_rewritten_highway_files_are_equivalent() -> None:
    old = parse_ir((HERE / "highway_v1.ssc").read_text())
    assert diff(old, old).equivalent
    new = parse_ir((ROOT / "rules" / "highway.ssc").read_text())
    result = diff(old, new)
    assert result.equivalent and result.pairs_checked > 0


def test_the_crosswalk_rewrite_with_families_is_equivalent_to_version_1() -> None:
    old = parse_ir((HERE / "crosswalk_v1.ssc").read_text())
    new = parse_ir((ROOT / "rules" / "crosswalk.ssc").read_text())
    assert diff(old, new).equivalent


def test_the_exact_stop_variant_only_widens_except_where_it_brakes_instead_of_pushing_through() -> None:
    old = parse_ir((HERE / "crosswalk_v1.ssc").read_text())
    new = parse_ir((ROOT / "rules" / "exact" / "crosswalk.ssc").read_text())
    result = diff(old, new)
    assert not result.equivalent and not result.inconclusive
    old_rs, new_rs = Ruleset.from_ir(old), Ruleset.from_ir(new)
    for r in result.regions:
        # each witness replays: one file allows the action there, the other does not
        assert r.replayed, r
        assert _allows(old_rs, r.mode, r.action) == (r.allowed_by == "old"), r
        assert _allows(new_rs, r.mode, r.action) == (r.allowed_by == "new"), r
        if r.allowed_by == "old":  # the one narrowing: a stoppable car brakes for a walker
            assert (r.old, r.new) == ("rule `walking_committed`", "rule `brake`")
        else:
            assert r.new in ("rule `coast`", "rule `brake`")
    assert {r.allowed_by for r in result.regions} == {"old", "new"}


def test_a_changed_bound_is_found_with_a_witness_for_each_direction() -> None:
    a, b = parse_ir(SMALL % "0"), parse_ir(SMALL % "1")
    result = diff(a, b)
    (region,) = result.regions
    assert (region.old, region.new, region.allowed_by, region.action) == ("rule `r2`", "rule `r2`", "old", {"a": 0})
    assert 0 <= region.mode["x"] < 8 and not (region.mode["x"] < 5 and region.mode["light"] == "red")
    assert result.widens("old") and not result.widens("new")


def test_different_mode_spaces_cannot_be_compared() -> None:
    with pytest.raises(Incomparable):
        diff(parse_ir(SMALL % "0"), parse_ir((SMALL % "0").replace("[0, 10]", "[0, 11]")))


def test_cli_exit_codes_and_json(tmp_path: Path) -> None:
    from runtime.applications.cli import app

    a, b = tmp_path / "a.ssc", tmp_path / "b.ssc"
    a.write_text(SMALL % "0")
    b.write_text(SMALL % "1")
    runner = CliRunner()
    same = runner.invoke(app, ["diff", str(a), str(a)])
    assert same.exit_code == 0 and "equivalent" in same.output
    differ = runner.invoke(app, ["diff", str(a), str(b), "--format", "json"])
    assert differ.exit_code == 1
    doc = json.loads(differ.output)
    assert doc["equivalent"] is False and doc["regions"][0]["allowed_by"] == "old"
    assert runner.invoke(app, ["diff", str(a), str(tmp_path / "missing.ssc")]).exit_code == 2
    b.write_text("ruleset broken\n")
    assert runner.invoke(app, ["diff", str(a), str(b)]).exit_code == 2


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(gen=rulesets(max_rules=5, v2=True), seed=st.integers(0, 2**16))
def test_reordered_rules_differ_exactly_where_sampling_finds_a_difference(gen, seed: int) -> None:
    """Reversing the rule order: each reported witness replays, and where diff says the files are
    equivalent, no sampled mode tells them apart."""
    ir = gen.ir
    flipped = ir.model_copy(update={"rules": list(reversed(ir.rules))})
    result = diff(ir, flipped)
    a, b = Ruleset.from_ir(ir), Ruleset.from_ir(flipped)
    for r in result.regions:
        if r.replayed:  # (otherwise an exact witness on a boundary with no interior point, e.g. `x == 1`)
            assert _allows(a, r.mode, r.action) != _allows(b, r.mode, r.action), r
    if result.equivalent:
        rng = np.random.default_rng(seed)
        cols = [rng.uniform(float(v.lo), float(v.hi), 400) if v.kind == "real" else rng.integers(0, len(v.members), 400)
                for v in ir.mode]
        X = np.column_stack(cols).astype(float)
        ok = np.ones(len(X), bool)
        if ir.assumes:
            from numerla_dsl.interpreter import Interpreter

            it = Interpreter(ir)
            ok = np.array([all(it.holds(s.pred, it.read(x)) for s in ir.assumes) for x in X])
        da, db = a.decide_batch(X), b.decide_batch(X)
        for name in da.masks:
            assert np.array_equal(da.masks[name][ok], db.masks[name][ok])
        for name in da.intervals:
            assert np.allclose(da.intervals[name][ok], db.intervals[name][ok])
