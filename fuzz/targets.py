"""The fuzz targets: each takes one input (bytes) and raises on a finding, else returns.

* `frontend`: the bytes as a rule file through the front end (`check`) and the renderers. No input
  raises; every diagnostic has a sane position and a one-line message; strict JSON and SARIF; an IR
  it accepts is well formed (`ir_check`), compiles, and survives the JSON round trip.
* `fmt`: the formatter round trip. A file that formats formats to itself again, and the formatted
  file lowers to the same IR (spans and source texts aside).
* `monitor`: a random rule file (`tests.strategies.rulesets`) and hostile inputs (out-of-space,
  wrongly typed, bool, garbage) through `Monitor.decide / filter / mask / interval / prepare`. No call
  raises; an in-space mode decides as the reference interpreter does; every applied action lies
  inside the decision's allowed set; every interval end is a float inside the exact set; and a
  caller that writes to a decision changes nothing that anyone else sees.
* `verdict`: a random rule file's lint verdicts against a grid oracle (every threshold, the floats
  either side, the midpoints; `tests.numerla_dsl.analysis.verdict_oracle`).

`monitor` and `verdict` are Hypothesis tests: their bytes are Hypothesis's choice sequence
(`fuzz_one_input`), so the same function runs under atheris, under Hypothesis alone and in pytest.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction
from typing import Any, Callable

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

MAX_BYTES = 8192  # a rule file is a few KB; the parser's speed on huge inputs is a benchmark's job


# ---------------------------------------------------------------------- the front end


def _strict_loads(text: str) -> Any:
    def refuse(token: str) -> None:
        raise AssertionError(f"not strict JSON: {token}")

    return json.loads(text, parse_constant=refuse)


def frontend(data: bytes) -> None:
    from numerla_dsl.compiled import Ruleset
    from numerla_dsl.frontend import check, decode_source
    from numerla_dsl.ir_check import problems
    from numerla_dsl.lint import FileResult
    from numerla_dsl.render import render_github, render_json, render_sarif, render_text

    data = data[:MAX_BYTES]
    text, diags = decode_source(data, "fuzz.ssc")
    ir = None
    if text is not None:
        ir, diags = check(text, "fuzz.ssc")
    for d in diags:
        assert d.line >= 1 and d.column >= 1 and (d.end_line, d.end_column) > (d.line, d.column), d
        assert "\n" not in d.message and "internal" not in d.message.lower(), d.message
    result = FileResult("fuzz.ssc", text, diags)
    render_text([result])
    render_github([result])
    _strict_loads(render_json([result]))
    _strict_loads(render_sarif([result]))
    if ir is None:
        assert any(d.severity == "error" for d in diags), "no IR and no error"
        return
    assert problems(ir) == [], problems(ir)
    Ruleset.from_ir(ir)
    assert Ruleset.from_json(ir.model_dump_json()).ir == ir


# ---------------------------------------------------------------------- fmt


def _meaning(node: Any) -> Any:
    """An IR dump without what formatting may change (spans, source texts, the path)."""
    if isinstance(node, dict):
        return {k: _meaning(v) for k, v in node.items() if k not in ("span", "text", "source_path")}
    if isinstance(node, list):
        return [_meaning(v) for v in node]
    return node


def fmt(data: bytes) -> None:
    from numerla_dsl.formatter import FormatError, format_text
    from numerla_dsl.frontend import check, decode_source

    text, _ = decode_source(data[:MAX_BYTES], "fuzz.ssc")
    if text is None:
        return
    try:
        once = format_text(text, "fuzz.ssc")
    except FormatError as e:
        assert "internal" not in str(e).lower(), str(e)
        return
    assert format_text(once, "fuzz.ssc") == once, "fmt is not idempotent"
    before, was = check(text, "fuzz.ssc")
    after, now = check(once, "fuzz.ssc")
    assert sorted(d.code for d in was) == sorted(d.code for d in now), "fmt changed the diagnostics"
    assert (before is None) == (after is None)
    if before is not None and after is not None:
        assert _meaning(before.model_dump(mode="json")) == _meaning(after.model_dump(mode="json")), "fmt changed the meaning"


# ---------------------------------------------------------------------- the monitor

_FUZZ = settings(
    deadline=None, database=None, max_examples=10**9, suppress_health_check=list(HealthCheck), derandomize=False
)

_GARBAGE = st.sampled_from([None, True, False, "", "x", b"\x00", [], {}, [1.0], object(), 10**400, -(10**400),
                            Fraction(1, 3), complex(1, 1), float("nan"), float("inf")])


def _hostile_mode(data: Any, gen: Any) -> Any:
    from tests.strategies import modes

    m = data.draw(modes(gen))
    kind = data.draw(st.integers(0, 9))
    names = [v.name for v in gen.ir.mode]
    if kind == 0 and names:  # one field of the wrong type (bool included)
        m[data.draw(st.sampled_from(names))] = data.draw(_GARBAGE)
    elif kind == 1:
        m[data.draw(st.sampled_from(["zzz", "X", ""]))] = 1.0
    elif kind == 2:  # a vector, possibly of the wrong length
        vec = [m.get(n, math.nan) for n in names]
        return vec[: data.draw(st.integers(0, len(vec)))] if data.draw(st.booleans()) else vec
    elif kind == 3:
        return data.draw(_GARBAGE)
    return m


def _actions(data: Any, ir: Any) -> Any:
    from numerla_dsl import ir as I

    main = next((c for c in ir.controls if c.role == "action"), ir.controls[0])
    if data.draw(st.booleans()):  # a mapping of rule-file values
        out = {}
        for c in ir.controls:
            if data.draw(st.booleans()):
                if isinstance(c, I.Interval):
                    out[c.name] = data.draw(st.floats(float(c.lo) - 1, float(c.hi) + 1) | st.just(math.nan))
                else:
                    out[c.name] = data.draw(st.sampled_from(list(c.choices)) | _GARBAGE)
        return out
    if isinstance(main, I.Interval):
        return data.draw(st.floats(allow_nan=True) | _GARBAGE)
    return data.draw(st.integers(-2, len(main.choices) + 1) | st.floats() | _GARBAGE)


def _inside(rs: Any, d: Any, control: str, value: Any) -> bool:
    from numerla_dsl import ir as I

    ctl = rs.ir.control(control)
    if isinstance(ctl, I.Interval):
        return d.allows(control, value)
    k = value if isinstance(value, int) else rs.choice_index(control, value)
    return bool(d.masks[control][k])


def _try_mutate(d: Any) -> None:
    """What a careless caller does to a decision it got (each attempt may rightly be refused)."""
    import numpy as np

    attempts: list[Callable[[], None]] = []
    for name, mask in list(d.masks.items()):
        attempts.append(lambda n=name, m=mask: d.masks.__setitem__(n, np.ones_like(np.asarray(m))))
        attempts.append(lambda m=mask: m.__setitem__(slice(None), True))
    for name in list(d.intervals):
        attempts.append(lambda n=name: d.intervals.__setitem__(n, (-1e300, 1e300)))
        attempts.append(lambda n=name: d.interval_open.__setitem__(n, (False, False)))
    attempts += [d.masks.clear, d.intervals.clear, d.interval_open.clear]
    for attempt in attempts:
        try:
            attempt()
        except (TypeError, ValueError, AttributeError):
            pass


def _same(a: Any, b: Any) -> bool:
    import numpy as np

    return (
        (a.rule, a.source, a.reason_code) == (b.rule, b.source, b.reason_code)
        and a.masks.keys() == b.masks.keys()
        and all(np.array_equal(a.masks[k], b.masks[k]) for k in a.masks)
        and dict(a.intervals) == dict(b.intervals)
        and dict(a.interval_open) == dict(b.interval_open)
    )


def monitor(data: Any) -> None:
    import warnings

    with warnings.catch_warnings():  # the monitor's warn-once configuration hints: expected here
        warnings.simplefilter("ignore")
        _monitor(data)


def _monitor(data: Any) -> None:
    import numpy as np

    from numerla_dsl.compiled import Ruleset
    from numerla_dsl.interpreter import Interpreter
    from runtime.embedding.monitor import Monitor
    from tests.strategies import rulesets

    gen = data.draw(rulesets(max_rules=4))
    rs = Ruleset.from_ir(gen.ir)
    m, fresh = Monitor(rs), Monitor(Ruleset.from_ir(gen.ir))
    interp = Interpreter(gen.ir)
    seen = []
    for _ in range(data.draw(st.integers(1, 4))):
        mode = _hostile_mode(data, gen)
        d = m.decide(mode)
        assert _same(d, fresh.decide(mode)), "decisions of one mode differ between monitors"
        if isinstance(mode, dict) and not d.out_of_space and d.reason_code != "error":
            ref = interp.decide(mode)
            assert (d.rule, d.source, d.reason_code) == (ref.rule, ref.source, ref.reason_code), (mode, d, ref)
            for k in d.masks:
                assert np.array_equal(d.masks[k], ref.masks[k]), (mode, k)
        for name in d.intervals:  # float-exact: each end is a float of the allowed set
            lo, hi = d.intervals[name]
            lo_open, hi_open = d.interval_open.get(name, (False, False))
            if d.source != "fallback" and isinstance(mode, dict):
                exact = interp.exact_interval(mode, name)
                assert _exact_end(lo, lo_open, exact, True) and _exact_end(hi, hi_open, exact, False), (mode, name, d.intervals[name], exact)
        action = _actions(data, gen.ir)
        applied, rec = m.filter(mode, action, None)
        if rec.source == d.source and rec.reason_code != "error":
            if isinstance(applied, dict):
                for name, value in applied.items():
                    assert _inside(rs, d, name, value), (mode, action, applied)
            else:
                assert _inside(rs, d, m.action, applied if not isinstance(applied, float) else applied), (mode, action, applied)
        for name in [c.name for c in gen.ir.controls]:
            try:
                m.mask(mode, name) if name in d.masks else m.interval(mode, name)
            except ValueError as e:
                raise AssertionError(f"mask/interval raised for {name}: {e}") from e
        seen.append((mode, d))
        _try_mutate(d)
    for mode, _ in seen:  # what careless callers did is seen by no one else
        assert _same(m.decide(mode), fresh.decide(mode)), f"a caller's write changed the decision of {mode!r}"
    nan_mode = {v.name: math.nan for v in gen.ir.mode}
    _try_mutate(m.decide(nan_mode))
    assert _same(m.decide(nan_mode), fresh.decide(nan_mode)), "a caller's write changed the fallback"
    forecast = [data.draw(st.just(mode)) for mode, _ in seen]
    forecast.append([(0.6, seen[0][0]), (0.4, seen[-1][0])])
    forecast.append(data.draw(_GARBAGE))
    out = m.prepare(forecast)
    assert len(out) == len(forecast)


def _exact_end(x: float, opened: bool, exact: tuple[Fraction, bool, Fraction, bool], lower: bool) -> bool:
    """Whether the float end `x` (open or not) gives exactly the floats of the exact interval on its
    side: the first float it admits is inside the exact set and the float beyond it is not."""
    lo, lo_open, hi, hi_open = exact
    step = math.inf if lower else -math.inf
    first = math.nextafter(x, step) if opened else x
    beyond = math.nextafter(first, -step)

    def inside(f: float) -> bool:
        q = Fraction(f)
        return (lo < q if lo_open else lo <= q) if lower else (q < hi if hi_open else q <= hi)

    return inside(first) and not inside(beyond)


# ---------------------------------------------------------------------- lint verdicts


def verdict(data: Any) -> None:
    from tests.numerla_dsl.analysis.verdict_oracle import check_verdicts, grid_modes
    from tests.strategies import rulesets

    gen = data.draw(rulesets(max_rules=5))
    check_verdicts(gen, grid_modes(gen, seed=data.draw(st.integers(0, 2**16))))


def hypothesis_test(body: Callable[[Any], None], max_examples: int = 10**9) -> Any:
    """`body(data)` as a Hypothesis test (`st.data()`), for `fuzz_one_input` or a bounded run."""
    return settings(_FUZZ, max_examples=max_examples)(given(st.data())(body))


def _hypothesis_bytes(body: Callable[[Any], None]) -> Callable[[bytes], None]:
    test = hypothesis_test(body)

    def run(data: bytes) -> None:
        test.hypothesis.fuzz_one_input(data)

    return run


#: name -> a function of one input (bytes); raises on a finding
TARGETS: dict[str, Callable[[bytes], None]] = {
    "frontend": frontend,
    "fmt": fmt,
    "monitor": _hypothesis_bytes(monitor),
    "verdict": _hypothesis_bytes(verdict),
}
#: the targets whose input is the rule file itself (a corpus of .ssc files); the others take
#: Hypothesis choice sequences
TEXT_TARGETS = ("frontend", "fmt")
