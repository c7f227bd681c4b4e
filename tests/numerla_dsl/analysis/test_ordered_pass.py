"""The ordered pass's cheap proofs (`numerla_dsl.analysis.ordered_pass`) against the verdicts.

`Pass.probe` answers "decides" (rule i is neither vacuous nor shadowed) or "holds" (not vacuous)
without the solver; a "holds" probe with a short prefix also evaluates the prefix, so that one
search serves SSC103 and SSC102. Every such answer must agree with the reference pass's verdicts
(`reduce_prefix=False`, which never drops a prefix rule).
"""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings

from numerla_dsl.analysis import ordered_pass
from numerla_dsl.diagnostics import Diagnostic
from tests.numerla_dsl.analysis.test_sampling import _slabs
from tests.strategies import rulesets

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _recorded_run(ir, monkeypatch, reduce_prefix: bool = True) -> tuple[list[Diagnostic], list, list]:
    """The pass's diagnostics, every probe (rule, want, answer) and every search's rule."""
    probes: list = []
    searches: list = []
    probe, search = ordered_pass.Pass.probe, ordered_pass.Pass.search

    def recording_probe(self, i, want="decides"):
        answer = probe(self, i, want)
        probes.append((i, want, answer))
        return answer

    def recording_search(self, i, *args, **kwargs):
        searches.append(i)
        return search(self, i, *args, **kwargs)

    monkeypatch.setattr(ordered_pass.Pass, "probe", recording_probe)
    monkeypatch.setattr(ordered_pass.Pass, "search", recording_search)
    out = ordered_pass.run(ir, 20.0, reduce_prefix)
    monkeypatch.undo()
    return out, probes, searches


@SETTINGS
@given(gen=rulesets(max_rules=6))
def test_every_probe_answer_agrees_with_the_reference_verdicts(gen):
    import pytest

    ir = gen.ir
    with pytest.MonkeyPatch.context() as mp:
        out, probes, _ = _recorded_run(ir, mp)
    reference = ordered_pass.run(ir, 20.0, reduce_prefix=False)
    assert sorted((d.code, d.rule or "") for d in out) == sorted((d.code, d.rule or "") for d in reference)
    if any(d.code == "SSC107" for d in reference):
        return
    vacuous = {d.rule for d in reference if d.code == "SSC103"}
    shadowed = {d.rule for d in reference if d.code == "SSC102"}
    for i, want, answer in probes:
        name = ir.rules[i].name
        if answer in ("holds", "decides"):
            assert name not in vacuous, (name, want, answer)
        if answer == "decides":
            assert name not in shadowed, (name, want, answer)


def test_a_nested_slab_costs_one_search(monkeypatch):
    # `L < c_k`, c_k rising: the prefix of rule k is rule k - 1 alone (`covered_by`), so the
    # vacuity probe also finds where rule k decides, and SSC102 needs no second search
    ir = _slabs(60)
    out, probes, searches = _recorded_run(ir, monkeypatch)
    assert out == []
    assert len(searches) <= len(ir.rules), len(searches)
    assert all(answer == "decides" for _, _, answer in probes)


@SETTINGS
@given(gen=rulesets(max_rules=6))
def test_one_overlap_row_is_the_matrix_row(gen):
    # beyond `_OVERLAP_MATRIX_MAX` rules the rows are computed one at a time (every dimension in
    # one comparison): the same booleans as the matrix's
    from tests.numerla_dsl.analysis.test_sampling import built_pass

    p, _ = built_pass(gen.ir)
    n = len(p.boxes)
    matrix = p._overlap_rows(slice(0, n), n)
    for i in range(n):
        for upto in (i, n):
            assert (p._overlap_rows(slice(i, i + 1), upto)[0] == matrix[i, :upto]).all()
