"""Well-formedness of an IR that did not come from the front end (`Ruleset.from_json`).

The front end's checks (SSC001-SSC008) make every IR it produces well formed; an IR loaded from
JSON (`numerla compile` output, possibly edited or produced by another tool) gets the same
guarantees here before it is compiled: the JSON schema says what a field holds, not that a range is
ordered, a name unique or a value one of the choices. `problems(ir)` lists every violation; an
empty list means the compiled function's assumptions hold.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Iterator
from fractions import Fraction

from numerla_dsl import ir as I


def problems(ir: I.RulesetIR) -> list[str]:
    """Every way `ir` is malformed (empty when it is well formed)."""
    out: list[str] = []
    out += _duplicates("mode variable", (v.name for v in ir.mode))
    out += _duplicates("control", (c.name for c in ir.controls))
    out += [f"{n!r} is both a mode variable and a control" for n in sorted({v.name for v in ir.mode} & {c.name for c in ir.controls})]
    out += _duplicates("rule", (r.name for r in ir.rules))
    out += _duplicates("requirement", (r.name for r in ir.requires))
    out += _duplicates("forbid", (f.name for f in ir.forbids))
    for v in ir.mode:
        if isinstance(v, I.RealVar) and v.lo > v.hi:
            out.append(f"mode variable {v.name!r} has an inverted range [{v.lo}, {v.hi}]")
        if isinstance(v, I.EnumVar):
            if not v.members:
                out.append(f"enumeration {v.name!r} has no members")
            out += _duplicates(f"member of {v.name!r}", v.members)
    for c in ir.controls:
        if isinstance(c, I.Interval):
            if c.lo > c.hi:
                out.append(f"control {c.name!r} has an inverted range [{c.lo}, {c.hi}]")
        else:
            if not c.choices:
                out.append(f"control {c.name!r} has no choices")
            out += _duplicates(f"choice of {c.name!r}", (str(x) for x in c.choices))
    controls = {c.name: c for c in ir.controls}
    reals = {v.name for v in ir.mode if isinstance(v, I.RealVar)}
    enums = {v.name: v for v in ir.mode if isinstance(v, I.EnumVar)}
    fb = ir.fallback.values
    out += [f"the fallback names unknown control {n!r}" for n in fb if n not in controls]
    for c in ir.controls:
        if c.name not in fb:
            out.append(f"the fallback gives no value for {c.name!r}")
        elif not _is_value(c, fb[c.name]):
            out.append(f"the fallback value {fb[c.name]!r} is not a value of {c.name!r}")
    places: list[tuple[str, I.AllowSet]] = [(f"rule {r.name!r}", r.allow) for r in ir.rules]
    places += [(f"forbid {f.name!r}", f.allow) for f in ir.forbids]
    if ir.otherwise is not None:
        places.append(("otherwise", ir.otherwise.allow))
    for where, allow in places:
        for con in allow.constraints:
            c = controls.get(con.control)
            if c is None:
                out.append(f"{where}: unknown control {con.control!r}")
            elif isinstance(con, I.Member):
                bad = [v for v in con.values if not _is_value(c, v)]
                if bad:
                    out.append(f"{where}: {', '.join(map(str, bad))} is not a choice of {c.name!r}")
                if isinstance(c, I.Interval) and len(con.values) != 1:
                    out.append(f"{where}: the interval {c.name!r} can only be restricted to one value")
            elif isinstance(c, I.SymbolicChoice):
                out.append(f"{where}: the symbolic control {c.name!r} cannot be bounded by a number")
            else:
                out += [f"{where}: {n!r} is not a real mode variable" for n in _expr_names(con.bound) - reals]
    preds = [(f"rule {r.name!r}", r.when) for r in ir.rules] + [(f"forbid {f.name!r}", f.when) for f in ir.forbids]
    preds += [("an assume", a.pred) for a in ir.assumes]
    preds += [(f"requirement {r.name!r}", p) for r in ir.requires for p in (r.pred, r.constraint)]
    for where, pred in preds:
        for node in _walk(pred):
            if isinstance(node, I.Cmp):
                out += [f"{where}: {n!r} is not a real mode variable" for n in _expr_names(node.expr) - reals]
            elif isinstance(node, I.EnumIn):
                var = enums.get(node.var)
                if var is None:
                    out.append(f"{where}: {node.var!r} is not an enumerated mode variable")
                else:
                    out += [f"{where}: {m!r} is not a member of {var.name!r}" for m in node.members if m not in var.members]
            elif isinstance(node, (I.CtlCmp, I.CtlIn)) and node.control not in controls:
                out.append(f"{where}: unknown control {node.control!r}")
    return out


def _duplicates(what: str, names: Iterable[str]) -> list[str]:
    return [f"duplicate {what} {n!r}" for n, k in Counter(names).items() if k > 1]


def _is_value(c: I.NumericChoice | I.SymbolicChoice | I.Interval, v: Fraction | str) -> bool:
    if isinstance(c, I.SymbolicChoice):
        return isinstance(v, str) and v in c.choices
    if isinstance(v, str):
        return False
    if isinstance(c, I.NumericChoice):
        return Fraction(v) in c.choices
    return c.lo <= v <= c.hi


def _expr_names(e: I.Expr) -> set[str]:
    if isinstance(e, I.Linear):
        return set(e.coeffs)
    names: set[str] = set()
    stack: list[I.Poly] = [e]
    while stack:
        p = stack.pop()
        for m in p.terms:
            for f in m.factors:
                if isinstance(f, str):
                    names.add(f)
                else:
                    stack.extend(f.args)
    return names


def _walk(p: I.Pred) -> Iterator[I.Pred]:
    stack = [p]
    while stack:
        node = stack.pop()
        yield node
        if isinstance(node, (I.And, I.Or)):
            stack.extend(node.args)
        elif isinstance(node, I.Not):
            stack.append(node.arg)
