"""Guard synthesis: every novel sample is inside (exactly), known samples are cut where they can be."""

from __future__ import annotations

from fractions import Fraction

from hypothesis import given, settings
from hypothesis import strategies as st

from numerla_dsl.ir import EnumVar, Fallback, NumericChoice, RealVar, RulesetIR
from runtime.synthesis.ssca.guard import linear_source, synthesize_guard

IR = RulesetIR(
    name="t",
    mode=[
        RealVar(name="d", lo=Fraction(0), hi=Fraction(100)),
        RealVar(name="v", lo=Fraction(-1), hi=Fraction(3)),
        EnumVar(name="light", members=["unseen", "red", "green"]),
    ],
    controls=[NumericChoice(name="a", choices=[Fraction(1), Fraction(0), Fraction(-1)])],
    fallback=Fallback(values={"a": Fraction(-1)}),
)

real = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)
light = st.sampled_from(["unseen", "red", "green"])
sample = st.fixed_dictionaries({"d": real, "v": real, "light": light})


@settings(max_examples=40, deadline=None)
@given(novel=st.lists(sample, min_size=1, max_size=25), known=st.lists(sample, max_size=40))
def test_guard_contains_every_novel_sample(novel, known):
    for relax in (False, True):
        g = synthesize_guard(IR, novel, known, relax=relax)
        assert all(g.contains(s) for s in novel), g.to_source()


@settings(max_examples=25, deadline=None)
@given(novel=st.lists(sample, min_size=1, max_size=15), known=st.lists(sample, max_size=30))
def test_guard_source_and_pred_agree_with_contains(novel, known):
    """The printed predicate, parsed back by the real front end, decides like `contains`."""
    from numerla_dsl import frontend
    from numerla_dsl.compiled import Ruleset

    g = synthesize_guard(IR, novel, known)
    text = (
        "ruleset t\nmode {\n  d : real [-1000, 1000]\n  v : real [-1000, 1000]\n  light : {unseen, red, green}\n}\n"
        "action a : {1, 0, -1}\n"
        f"rule g:\n  when {g.to_source()}\n  allow *\n"
        "fallback a = -1\n"
    )
    ir, diags = frontend.check(text, "g.ssc")
    assert ir is not None, [d.message for d in diags]
    rs = Ruleset.from_ir(ir)
    for s in list(novel) + list(known):
        assert (rs.decide(s).rule == "g") == g.contains(s), (s, g.to_source())


def test_relaxed_box_generalises_and_excludes_known():
    novel = [{"d": 10.0 + i, "v": 4.0 + i / 100, "light": "red"} for i in range(20)]
    known = [{"d": float(i), "v": float(i % 4) - 1, "light": "green"} for i in range(100)]
    tight = synthesize_guard(IR, novel, known, relax=False)
    loose = synthesize_guard(IR, novel, known, relax=True)
    # every novel sample was beyond v's old upper bound 3: the guard says so, and needs no more
    assert loose.to_source() == "v > 3"
    assert "10 <= d <= 29" in tight.to_source()
    assert not any(loose.contains(k) for k in known)
    assert loose.contains({"d": 80.0, "v": 4.5, "light": "green"})  # generalises
    assert not tight.contains({"d": 80.0, "v": 4.5, "light": "green"})


def test_halfspace_cuts_known_samples_inside_the_box():
    # novel on the diagonal v = d / 30, known just above it: no box face can exclude them
    novel = [{"d": float(x), "v": x / 30, "light": "red"} for x in range(3, 30)]
    known = [{"d": float(x) + 0.5, "v": x / 30 + 0.2, "light": "red"} for x in range(3, 28)]
    g = synthesize_guard(IR, novel, known, relax=False)
    assert g.halfspace is not None
    assert g.known_in_box > 0 and g.known_excluded_by_halfspace == g.known_in_box
    assert all(g.contains(s) for s in novel)
    box_only = synthesize_guard(IR, novel, known, relax=False, use_halfspace=False)
    assert sum(box_only.contains(k) for k in known) == g.known_in_box




def test_linear_source_writes_exact_terms():
    assert linear_source({"x": Fraction(-2), "y": Fraction(1, 2)}, Fraction(-3)) == "-2 * x + 0.5 * y - 3"
