"""The analyses' verdicts checked against the compiled function on a set of modes (sampled or a grid).

`check_verdicts(gen, modes)` is the oracle of the differential test (`test_differential`, dense
random sampling) and of the verdict fuzzer (`fuzz`, a grid over every threshold): what the modes
show, lint must have said, and what lint said, the modes must not contradict:
* a gap or an empty set that a mode shows is reported (SSC101 / SSC104 for that decider);
* a rule reported shadowed or vacuous (SSC102 / SSC103) decides on no mode, an `otherwise`
  reported unreachable (SSC106) decides on none, and SSC108 means no mode satisfies the assumptions;
* every SSC101 / SSC104 / SSC105 counterexample replays (`replay_oracle`).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from numerla_dsl import ir as I
from numerla_dsl.analysis import run_all
from numerla_dsl.compiled import REASON_CODES, Ruleset
from numerla_dsl.diagnostics import Diagnostic
from numerla_dsl.interpreter import Interpreter
from numerla_dsl.lint import LintOptions
from tests.numerla_dsl.analysis.replay_oracle import replay_problem


def assumed(ir: I.RulesetIR, modes: np.ndarray) -> np.ndarray:
    if not ir.assumes:
        return np.ones(len(modes), bool)
    interp = Interpreter(ir)
    ok = np.zeros(len(modes), bool)
    for k, row in enumerate(modes):
        values = interp.read(row)
        ok[k] = isinstance(values, dict) and all(interp.holds(a.pred, values) for a in ir.assumes)
    return ok


def grid_modes(gen, limit: int = 20_000, seed: int = 0) -> np.ndarray:
    """Every combination of, per real variable, its range ends, each threshold and the floats either
    side of it, and the midpoints between them; per enumeration, every member. A product larger than
    `limit` is subsampled (seeded)."""
    axes = []
    for v in gen.ir.mode:
        if isinstance(v, I.RealVar):
            pts = {float(v.lo), float(v.hi)}
            for t in gen.thresholds.get(v.name, []):
                f = float(t)
                pts |= {f, math.nextafter(f, math.inf), math.nextafter(f, -math.inf)}
            pts = sorted(x for x in pts if v.lo <= x <= v.hi)
            pts += [(a + b) / 2 for a, b in zip(pts, pts[1:])]
            axes.append(sorted(set(pts)))
        else:
            axes.append([float(i) for i in range(len(v.members))])
    total = math.prod(len(a) for a in axes)
    if total <= limit:
        return np.array(list(itertools.product(*axes)), dtype=float).reshape(-1, len(axes))
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.choice(np.array(a), limit) for a in axes])


def check_verdicts(gen, modes: np.ndarray, found: list[Diagnostic] | None = None, v2: bool = False) -> list[Diagnostic]:
    """Assert that lint's verdicts on `gen` agree with `modes` (see the module doc); returns them."""
    ir = gen.ir
    if found is None:
        found = run_all(ir, LintOptions(timeout=20.0))
    codes = [d.code for d in found]
    rs = Ruleset.from_ir(ir)
    batch = rs.decide_batch(modes)
    ok = assumed(ir, modes)
    reasons = np.array(REASON_CODES)[batch.reason_index]
    names = [r.name for r in ir.rules]
    if "SSC108" in codes:
        assert not ok.any(), "SSC108 reported, but a mode satisfies the assumptions"
        return found
    if ir.otherwise is None and (ok & (reasons == "no_rule")).any():
        k = int(np.flatnonzero(ok & (reasons == "no_rule"))[0])
        assert "SSC101" in codes, f"a gap at {modes[k].tolist()} is not reported"
    empty = np.flatnonzero(ok & (reasons == "empty_set"))
    if empty.size:
        interp = Interpreter(ir)
        reported = {d.rule for d in found if d.code == "SSC104"}
        for k in empty[:20]:
            idx = interp.deciding_index(interp.read(modes[k]))
            assert (None if idx is None else names[idx]) in reported, (modes[k].tolist(), reported)
    for d in found:
        if d.code in ("SSC102", "SSC103"):
            assert not (ok & (batch.rule_index == names.index(d.rule))).any(), d.message
        if d.code == "SSC106":
            assert not (ok & (batch.rule_index == -1)).any(), d.message
    for d in found:
        if d.code in ("SSC101", "SSC104", "SSC105"):
            if v2 and any("no float mode near this witness" in n for n in d.notes):
                continue
            assert replay_problem(ir, d, rs) is None, (d.message, replay_problem(ir, d, rs))
    return found
