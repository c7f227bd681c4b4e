"""Rules with the same guard as an earlier rule (`same_guard`, issue 20): a copy takes its first
occurrence's SSC103 / SSC102 answer. The verdicts must be those of the reference pass
(`reduce_prefix=False`, which derives every rule afresh) on random files with copied rules, and
`earlier_twins` must pair exactly the structurally equal guards.
"""

from __future__ import annotations

import re

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from numerla_dsl.analysis import ordered_pass
from numerla_dsl.analysis.same_guard import earlier_twins, structure
from numerla_dsl.frontend import check
from runtime.applications.bench.lint_shapes import SHAPES
from tests.strategies import nested_files

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _ir(text: str):
    ir, diags = check(text, "twins.ssc")
    assert ir is not None, [d.message for d in diags]
    return ir


@st.composite
def files_with_copies(draw) -> str:
    """A nested file with some of its rules copied (renamed, with any allowed set) further down."""
    lines = draw(nested_files()).splitlines()
    rules = [k for k, line in enumerate(lines) if line.startswith("rule ")]
    out = list(lines)
    for c in range(draw(st.integers(1, 6))):
        k = draw(st.sampled_from(rules))
        name, guard = re.match(r"rule (\w+): when (.*) allow ", lines[k]).groups()
        allow = draw(st.sampled_from(["*", "u <= 1", "u == 0", "u in {1, 2}"]))
        at = draw(st.integers(out.index(lines[k]) + 1, max(i for i, x in enumerate(out) if x.startswith("rule ")) + 1))
        out.insert(at, f"rule {name}_copy{c}: when {guard} allow {allow}")
    return "\n".join(out) + "\n"


@SETTINGS
@given(text=files_with_copies())
def test_copies_get_the_verdicts_of_the_reference_pass(text: str) -> None:
    ir = _ir(text)
    assert any(t is not None for t in earlier_twins(ir.rules))
    fast = ordered_pass.run(ir, 60.0)
    reference = ordered_pass.run(ir, 60.0, reduce_prefix=False)
    assert not any(d.code == "SSC107" for d in fast + reference)
    assert sorted((d.code, d.rule) for d in fast) == sorted((d.code, d.rule) for d in reference)


@SETTINGS
@given(text=nested_files())
def test_twins_are_exactly_the_equal_guards(text: str) -> None:
    rules = _ir(text).rules
    twins = earlier_twins(rules)
    for i, t in enumerate(twins):
        equal = [j for j in range(i) if structure(rules[j].when) == structure(rules[i].when)]
        assert t == (equal[0] if equal else None)


def test_spans_and_texts_do_not_matter_but_constants_do() -> None:
    ir = _ir("""ruleset t
mode { x : real [0, 10] }
action u : {0, 1}
rule a: when x < 5 and x > 1 allow *
rule b: when x <   5 and x > 1 allow u == 0
rule c: when x < 5 and x > 2 allow *
rule d: when x < 5 and x > 1 allow u == 1
rule e[k in 0..2]: when x < k + 1 allow *
fallback u = 0
""")
    names = [r.name for r in ir.rules]
    twins = {names[i]: (names[t] if t is not None else None) for i, t in enumerate(earlier_twins(ir.rules))}
    # b differs from a in spacing only (a different text, the same tree); c in a constant; the
    # family's members share their text but not their constants
    assert twins["b"] == "a" and twins["d"] == "a" and twins["c"] is None
    assert [twins[n] for n in names if n.startswith("e")] == [None, None, None]


def test_a_copy_is_caught_by_its_original_or_by_what_catches_the_original() -> None:
    """The shipped crosswalk rules twice: a copy of a live rule names that rule; a copy of a
    shadowed one names the same catching set as the original."""
    per_copy = len(_ir(SHAPES["crosswalk"](1)).rules)
    ir = _ir(SHAPES["crosswalk"](per_copy + 1))
    assert len(ir.rules) == 2 * per_copy
    by_rule = {d.rule: d for d in ordered_pass.run(ir, 60.0) if d.code == "SSC102"}
    for k in range(per_copy):
        name, copy = ir.rules[k].name, by_rule[ir.rules[per_copy + k].name]
        if name in by_rule:
            assert copy.message.split("earlier rule")[1] == by_rule[name].message.split("earlier rule")[1]
        else:
            assert f"earlier rule `{name}` catches" in copy.message
