"""`numerla verify`'s verdicts: proved only with a proof, counterexamples that replay exactly."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import pytest
from typer.testing import CliRunner

from numerla_dsl.frontend import check_with_safety
from numerla_dsl.verify.evaluate import encode_values, evaluate_term, holds
from numerla_dsl.verify.pipeline import VerifyOptions, verify
from numerla_dsl.verify.trace import deciding_rule
from runtime.applications.cli import app

HERE = Path(__file__).parent
runner = CliRunner()


def run(name_or_text: str, **options):
    text = (HERE / name_or_text).read_text() if name_or_text.endswith(".ssc") else name_or_text
    ruleset, model, diags = check_with_safety(text, "t.ssc")
    assert ruleset is not None, diags
    return ruleset, model, verify(ruleset, model, "t.ssc", VerifyOptions(**options))


def replay(ruleset, model, trace) -> None:
    """Every step of a trace follows from the one before under the exact semantics, with the rule
    the interpreter picks and an action its allowed set contains."""
    from numerla_dsl.interpreter import Interpreter

    dyn = model.dynamics
    for now, nxt in zip(trace.steps, trace.steps[1:]):
        assert now.rule == deciding_rule(ruleset, now.mode)
        env = encode_values(ruleset, now.mode)
        shown = {k: (v if isinstance(v, str) else float(v)) for k, v in now.mode.items()}
        decision = Interpreter(ruleset).decide(shown)
        for name, value in now.action.items():
            control = ruleset.control(name)
            assert decision.masks[name][control.choices.index(value)]
        env.update(encode_values(ruleset, now.action))
        for j in range(dyn.hold):
            drawn = {k.split("@")[0]: v for k, v in now.inputs.items() if (k.split("@")[1] if "@" in k else "0") == str(j)}
            for i in dyn.inputs:
                if hasattr(i, "members"):
                    drawn[i.name] = i.members.index(drawn[i.name])
            env.update(drawn)
            env.update({u.var: evaluate_term(u.term, env) for u in dyn.updates if u.term is not None})
        expected = encode_values(ruleset, nxt.mode)
        assert {k: env[k] for k in expected} == expected


def test_an_unsafe_braking_rule_gives_a_shortest_counterexample_that_replays() -> None:
    ruleset, model, result = run("braking_unsafe.ssc", horizon=20, falsify=0)
    assert result.verdict == "counterexample" and result.method == "bmc (depth 12)"
    assert [d.code for d in result.diagnostics] == ["SSC115"]
    trace = result.trace
    assert holds(model.init, encode_values(ruleset, trace.steps[0].mode))
    assert trace.steps[-1].broken == ["hazard `x > 60`"]
    assert all(not s.broken for s in trace.steps[:-1])
    replay(ruleset, model, trace)


@pytest.mark.parametrize("seed", [0, 1])
def test_falsification_finds_a_deep_crosswalk_collision_that_replays_exactly(seed: int) -> None:
    """A crosswalk mutant (coasting allowed 0.6 m too late in band 7) collides 15-60 decisions into
    an episode, far beyond bounded model checking's reach; falsification's run from `init` is a run
    of the model (the exact replay below) that ends in the hazard."""
    text = (HERE / "crosswalk_v1.ssc").read_text()
    mutated = text.replace("1.0625 * v_car - 0.6", "1.0625 * v_car - 1.2", 1)
    assert mutated != text
    ruleset, model, result = run(mutated, horizon=2, k=1, timeout=60, falsify=2000, seed=seed)
    assert result.verdict == "counterexample" and result.method.startswith("falsification"), result.diagnostics
    trace = result.trace
    assert len(trace.steps) > 10
    assert holds(model.init, encode_values(ruleset, trace.steps[0].mode))
    assert any(b.startswith("hazard") for b in trace.steps[-1].broken)
    assert all(not any(b.startswith("hazard") for b in s.broken) for s in trace.steps[:-1])
    replay(ruleset, model, trace)
    assert [d.code for d in result.diagnostics] == ["SSC109", "SSC115"]


def test_falsification_and_bmc_agree_on_the_braking_file() -> None:
    ruleset, model, result = run("braking_unsafe.ssc", horizon=20)
    assert result.method.startswith("falsification")
    replay(ruleset, model, result.trace)
    assert result.trace.steps[-1].broken == ["hazard `x > 60`"]
    assert len(result.trace.steps) - 1 >= 12  # never shorter than the shortest run bmc finds


def test_a_declared_inductive_invariant_proves_and_k_induction_proves_without_it() -> None:
    assert run("braking_safe.ssc")[2].method == "invariant"
    text = (HERE / "braking_safe.ssc").read_text()
    without = "\n".join(line for line in text.splitlines() if not line.startswith("invariant"))
    result = run(without, k=12)[2]
    assert result.verdict == "proved" and result.method.startswith("k-induction")


def test_a_wrong_invariant_is_ssc109_with_the_step_that_leaves_it() -> None:
    text = (HERE / "braking_safe.ssc").read_text().replace("<= 60", "<= 45")
    ruleset, model, result = run(text, horizon=3, k=1)
    d109 = [d for d in result.diagnostics if d.code == "SSC109"]
    assert result.verdict == "unknown" and d109
    now, nxt = result.trace.steps
    assert holds(model.invariants, encode_values(ruleset, now.mode))
    assert not holds(model.invariants, encode_values(ruleset, nxt.mode))
    replay(ruleset, model, result.trace)


ROOT = HERE.parents[2]


@pytest.mark.parametrize("path", ["tests/numerla_dsl/verify/crosswalk_v1.ssc", "rules/crosswalk.ssc", "rules/exact/crosswalk.ssc"])
def test_the_crosswalk_rules_are_proved_by_their_invariant(path: str) -> None:
    result = run((ROOT / path).read_text(), timeout=60)[2]
    assert (result.verdict, result.method) == ("proved", "invariant"), result.diagnostics


def test_the_shipped_crosswalk_carries_the_fixtures_model() -> None:
    """The shipped file's safety model is the fixture's (on which the mutation test and conform ran)."""
    def without_places(x):  # where a declaration stands and how it is spelt are not what it means
        if isinstance(x, dict):
            return {k: without_places(v) for k, v in x.items() if k not in ("span", "text")}
        return [without_places(v) for v in x] if isinstance(x, list) else x

    def meaning(path: Path) -> dict:
        return without_places(check_with_safety(path.read_text())[1].model_dump())

    assert meaning(ROOT / "rules" / "crosswalk.ssc") == meaning(HERE / "crosswalk_v1.ssc")


@pytest.mark.parametrize(
    "old, new",
    [
        ("to_crossing <= 1.15 * v_car - 0.155", "to_crossing <= 1.5 * v_car - 0.155"),  # commits too late
        ("0 <= d_ped <= 5.6 and v_car < 2", "0 <= d_ped <= 6.5 and v_car < 2"),  # "clear" too early
    ],
)
def test_crosswalk_mutants_are_never_proved(old: str, new: str) -> None:
    text = (HERE / "crosswalk_v1.ssc").read_text()
    assert old in text
    result = run(text.replace(old, new, 1), horizon=2, k=1, timeout=30)[2]
    assert result.verdict != "proved"
    assert any(d.code == "SSC109" for d in result.diagnostics)


def test_a_solver_time_out_is_unknown_never_proved() -> None:
    result = run("crosswalk_v1.ssc", timeout=0.001)[2]
    assert result.verdict == "unknown"


def test_an_empty_init_is_ssc113_and_not_a_proof() -> None:
    text = (HERE / "braking_safe.ssc").read_text().replace("init x == 0 and v == 0", "init x == 200")
    result = run(text)[2]
    assert result.verdict == "unknown" and [d.code for d in result.diagnostics] == ["SSC113"]


def test_cli_exit_codes_and_formats(tmp_path: Path) -> None:
    import json

    safe, unsafe = str(HERE / "braking_safe.ssc"), str(HERE / "braking_unsafe.ssc")
    r = runner.invoke(app, ["verify", safe])
    assert r.exit_code == 0 and "proved (invariant" in r.output
    r = runner.invoke(app, ["verify", unsafe, "--format", "json"])
    doc = json.loads(r.output)
    assert r.exit_code == 1 and doc["verdict"] == "counterexample" and len(doc["trace"]) == 13
    assert doc["trace"][-1]["broken"] == ["hazard `x > 60`"]
    r = runner.invoke(app, ["verify", unsafe, "--format", "sarif"])
    assert r.exit_code == 1 and json.loads(r.output)["runs"][0]["results"][0]["ruleId"] == "SSC115"
    bare = tmp_path / "bare.ssc"
    bare.write_text("ruleset b\nmode { x : real [0, 1] }\naction a : {0}\nfallback a = 0\n")
    r = runner.invoke(app, ["verify", str(bare)])
    assert r.exit_code == 2 and "SSC114" in r.output
    assert runner.invoke(app, ["verify", safe, "--format", "xml"]).exit_code == 2
    assert runner.invoke(app, ["verify", str(tmp_path / "missing.ssc")]).exit_code == 2


def test_exact_values_survive_in_the_trace() -> None:
    _, _, result = run("braking_unsafe.ssc", horizon=20)
    assert all(isinstance(v, Fraction) for s in result.trace.steps for v in s.mode.values())


def test_explain_step_replays_the_ssc109_counterexample() -> None:
    import shlex

    text = (HERE / "crosswalk_v1.ssc").read_text().replace("to_crossing <= 1.15 * v_car - 0.155", "to_crossing <= 1.5 * v_car - 0.155", 1)
    ruleset, model, diags = check_with_safety(text, "m.ssc")
    result = verify(ruleset, model, "m.ssc", VerifyOptions(horizon=0, k=1, timeout=30))
    d = next(d for d in result.diagnostics if d.code == "SSC109")
    line = next(n for n in d.notes if n.startswith("reproduce: "))
    args = shlex.split(line[len("reproduce: numerla "):])
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.ssc"
        path.write_text(text)
        args[1] = str(path)
        r = runner.invoke(app, [*args, "--format", "json"])
    import json

    doc = json.loads(r.output)
    assert r.exit_code == 0 and doc["allowed"] and doc["rule"] == result.trace.steps[0].rule
    assert doc["exact"] == {k: str(v) for k, v in result.trace.steps[1].mode.items() if isinstance(v, Fraction)}
    assert all(doc["before"][k] for k in doc["before"] if k.startswith("invariant"))
    assert not all(doc["after"][k] for k in doc["after"] if k.startswith("invariant"))


def test_the_bench_file_of_100_rules_is_proved_by_its_linear_invariant() -> None:
    from numerla_dsl.random_rules import banded

    ruleset, model, result = run(banded(100))
    assert len(ruleset.rules) == 100 and (result.verdict, result.method) == ("proved", "invariant")
