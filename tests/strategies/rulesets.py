"""Random rule files as IR and text: the differential tests' generator (see `tests.strategies`).

`rulesets()` draws a random rule file as BOTH its IR (built directly, the way the front end
lowers it: lets inlined, comparisons as `expr OP 0`, `!=`/`not in` as complements, `=>` as
`Or(Not(a), b)`) AND its source text in the language of `docs/language.md`, so a test
can compare the two routes. `modes(gen)` (`tests.strategies.modes`) draws modes for it, biased to the places where bugs live:
exactly on guard thresholds and range ends (and one ulp either side), near the zero set of
multi-variable comparisons, and outside the mode space (NaN, inf, out of range, unknown members,
missing fields).

Every constant is a multiple of 1/100, so the text writes it exactly as a decimal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from hypothesis import strategies as st

from numerla_dsl import ir as I
from numerla_dsl.rational import rational_text
from numerla_dsl.nonlinear import Term

Q = Fraction


def dec(q: Fraction) -> str:
    """A multiple of 1/100 as an exact decimal literal."""
    q = Fraction(q)
    assert (q * 100).denominator == 1, q
    return rational_text(q)


@dataclass
class Lin:
    """A linear expression over real mode variables, with the text that writes it."""

    coeffs: dict[str, Fraction]
    const: Fraction
    text: str

    def ir(self, minus: "Lin | None" = None) -> I.Linear:
        coeffs = dict(self.coeffs)
        const = self.const
        if minus is not None:
            for k, v in minus.coeffs.items():
                coeffs[k] = coeffs.get(k, Q(0)) - v
            const -= minus.const
        return I.Linear(coeffs={k: v for k, v in coeffs.items() if v != 0}, const=const)


def const_lin(q: Fraction) -> Lin:
    return Lin({}, Q(q), dec(q))


def _value_at(t: Term, name: str, x: Fraction) -> Fraction:
    from numerla_dsl.nonlinear import exact

    return exact(t.to_poly(), {name: x})


def term(lin: Lin) -> Term:
    """The lowering-time polynomial of a linear expression (for the v2 constructs)."""
    out = Term.number(lin.const)
    for v, c in lin.coeffs.items():
        out = out.plus(Term.var(v).scaled(c))
    return out


@dataclass
class GeneratedRuleset:
    ir: I.RulesetIR
    text: str
    # per real variable, the exact thresholds its one-variable comparisons use (for boundary modes)
    thresholds: dict[str, list[Fraction]] = field(default_factory=dict)
    # linear forms (expr == 0 is a boundary) over several variables, for near-tie modes
    forms: list[I.Linear] = field(default_factory=list)


_COEFFS = [Q(1), Q(-1), Q(2), Q(-2), Q(1, 2), Q(-1, 4), Q(3, 4), Q(1, 10), Q(3), Q(-3, 10)]


def _consts(lo: int = -20, hi: int = 20) -> st.SearchStrategy[Fraction]:
    return st.one_of(
        st.integers(lo, hi).map(Q),
        st.integers(lo * 4, hi * 4).map(lambda n: Q(n, 4)),
        st.integers(lo * 100, hi * 100).map(lambda n: Q(n, 100)),
    )


class _Builder:
    """Draws the pieces of one rule file; keeps the IR and the text in step."""

    def __init__(self, draw: Any, v2: bool = False):
        self.draw = draw
        self.v2 = v2  # grammar version 2: polynomials, min/max/abs, named predicates
        self.thresholds: dict[str, list[Fraction]] = {}
        self.forms: list[I.Linear] = []
        self.plets: list[tuple[str, Any]] = []  # named predicates: (name, IR)

    # -- declarations -----------------------------------------------------------------------
    def mode(self) -> list[I.RealVar | I.EnumVar]:
        n = self.draw(st.integers(2, 6))
        out: list[I.RealVar | I.EnumVar] = []
        for i in range(n):
            if i == 0 or self.draw(st.integers(0, 9)) < 7:
                lo = self.draw(_consts(-10, 10))
                width = self.draw(_consts(1, 20))
                out.append(I.RealVar(name=f"x{i}", lo=lo, hi=lo + width))
            else:
                k = self.draw(st.integers(2, 4))
                out.append(I.EnumVar(name=f"e{i}", members=[f"m{i}_{j}" for j in range(k)]))
        return out

    def controls(self) -> list[I.NumericChoice | I.SymbolicChoice | I.Interval]:
        n = self.draw(st.integers(1, 3))
        out: list[Any] = []
        for i in range(n):
            kind = self.draw(st.sampled_from(["numeric", "symbolic", "interval"]))
            role = self.draw(st.sampled_from(["action", "param"])) if kind == "interval" else "action"
            if kind == "numeric":
                vals = self.draw(st.lists(_consts(-3, 3), min_size=1, max_size=5, unique=True))
                out.append(I.NumericChoice(name=f"a{i}", choices=vals))
            elif kind == "symbolic":
                k = self.draw(st.integers(1, 4))
                out.append(I.SymbolicChoice(name=f"s{i}", choices=[f"S{i}_{j}" for j in range(k)]))
            else:
                lo = self.draw(_consts(-5, 5))
                width = self.draw(st.one_of(st.just(Q(0)), _consts(1, 10)))
                out.append(I.Interval(name=f"p{i}", role=role, lo=lo, hi=lo + width))
        return out

    # -- expressions ------------------------------------------------------------------------
    def linear(self, refs: list[tuple[str, Lin]], const_ok: bool = True) -> Lin:
        """1-2 terms over real variables or lets, maybe plus a constant."""
        k = self.draw(st.integers(1, min(2, len(refs))))
        picked = self.draw(st.lists(st.sampled_from(range(len(refs))), min_size=k, max_size=k, unique=True))
        coeffs: dict[str, Fraction] = {}
        const = Q(0)
        text = ""
        for j, idx in enumerate(picked):
            name, lin = refs[idx]
            c = self.draw(st.sampled_from(_COEFFS))
            for v, a in lin.coeffs.items():
                coeffs[v] = coeffs.get(v, Q(0)) + c * a
            const += c * lin.const
            mag = abs(c)
            if mag == 1:
                term = name
            elif mag.numerator == 1 and mag.denominator in (2, 4, 10) and self.draw(st.booleans()):
                term = f"{name} / {mag.denominator}"
            else:
                term = f"{dec(mag)} * {name}"
            if j == 0:
                text = term if c > 0 else f"-{term}"
            else:
                text += f" + {term}" if c > 0 else f" - {term}"
        if const_ok and self.draw(st.booleans()):
            k0 = self.draw(_consts(-10, 10))
            if k0 != 0:
                const += k0
                text += f" + {dec(k0)}" if k0 > 0 else f" - {dec(-k0)}"
        coeffs = {v: a for v, a in coeffs.items() if a != 0}
        return Lin(coeffs, const, text)

    def const_in_range(self, lin: Lin, spread: int = 0) -> Fraction:
        """A constant (multiple of 1/100) inside the range `lin` takes over the mode box, so that a
        comparison with it is neither always true nor always false (usually)."""
        a = lin.const + sum(min(c * v.lo, c * v.hi) for v in self.reals for n, c in lin.coeffs.items() if n == v.name)
        b = lin.const + sum(max(c * v.lo, c * v.hi) for v in self.reals for n, c in lin.coeffs.items() if n == v.name)
        lo_n, hi_n = math.ceil(a * 100) - spread, math.floor(b * 100) + spread
        if lo_n > hi_n:
            return self.draw(_consts(-15, 15))
        return self.draw(
            st.one_of(
                st.integers(lo_n, hi_n).map(lambda n: Q(n, 100)),
                st.integers(math.ceil(Q(lo_n, 25)), math.floor(Q(hi_n, 25))).map(lambda n: Q(n, 4))
                if math.ceil(Q(lo_n, 25)) <= math.floor(Q(hi_n, 25))
                else st.just(Q(lo_n, 100)),
            )
        )

    def note_form(self, lin: I.Linear) -> None:
        coeffs = {k: v for k, v in lin.coeffs.items() if v != 0}
        if len(coeffs) == 1:
            (v, c), = coeffs.items()
            self.thresholds.setdefault(v, []).append(-lin.const / c)
        elif len(coeffs) > 1:
            self.forms.append(lin)

    def pred(self, depth: int) -> tuple[Any, str]:
        """A predicate over the mode: (IR node, text)."""
        leafy = depth <= 0 or self.draw(st.integers(0, 9)) < 5
        if leafy:
            return self.atom()
        kind = self.draw(st.sampled_from(["and", "or", "not", "implies"]))
        if kind == "not":
            p, t = self.pred(depth - 1)
            return I.Not(arg=p, text=f"not ({t})"), f"not ({t})"
        if kind == "implies":
            a, ta = self.pred(depth - 1)
            b, tb = self.pred(depth - 1)
            text = f"({ta}) => ({tb})"
            return I.Or(args=[I.Not(arg=a, text=ta), b], text=text), text
        n = self.draw(st.integers(2, 3))
        parts = [self.pred(depth - 1) for _ in range(n)]
        text = f" {kind} ".join(f"({t})" for _, t in parts)
        node = (I.And if kind == "and" else I.Or)(args=[p for p, _ in parts], text=text)
        return node, text

    def atom(self) -> tuple[Any, str]:
        kinds = ["cmp", "cmp", "cmp", "chain", "const"]
        if self.enums:
            kinds += ["enum", "enum"]
        if len(self.reals) >= 2:
            kinds.append("cmp2")
        if self.v2:
            kinds += ["square", "product", "minmax", "abs"]
            if self.plets:
                kinds.append("plet")
        kind = self.draw(st.sampled_from(kinds))
        if kind == "plet":
            name, node = self.draw(st.sampled_from(self.plets))
            return I.And(args=[node], text=name), name
        if kind in ("square", "product", "minmax", "abs"):
            return self.poly_atom(kind)
        if kind == "const":
            v = self.draw(st.booleans())
            return I.Const(value=v, text="true" if v else "false"), "true" if v else "false"
        if kind == "enum":
            var = self.draw(st.sampled_from(self.enums))
            form = self.draw(st.sampled_from(["==", "!=", "in", "not in"]))
            if form in ("==", "!="):
                m = self.draw(st.sampled_from(var.members))
                text = f"{var.name} {form} {m}"
                members = [m] if form == "==" else [x for x in var.members if x != m]
            else:
                ms = self.draw(st.lists(st.sampled_from(var.members), min_size=1, unique=True))
                text = f"{var.name} {form} {{{', '.join(ms)}}}"
                members = ms if form == "in" else [x for x in var.members if x not in ms]
            return I.EnumIn(var=var.name, members=members, text=text), text
        refs = self.refs
        if kind == "chain":
            lin = self.linear(refs, const_ok=False)
            a, b = sorted([self.const_in_range(lin), self.const_in_range(lin)])
            op1 = self.draw(st.sampled_from(["<", "<="]))
            op2 = self.draw(st.sampled_from(["<", "<="]))
            t1, t2 = f"{dec(a)} {op1} {lin.text}", f"{lin.text} {op2} {dec(b)}"
            c1 = I.Cmp(expr=const_lin(a).ir(lin), op=op1, text=t1)
            c2 = I.Cmp(expr=lin.ir(const_lin(b)), op=op2, text=t2)
            self.note_form(c1.expr)
            self.note_form(c2.expr)
            text = f"{dec(a)} {op1} {lin.text} {op2} {dec(b)}"
            return I.And(args=[c1, c2], text=text), text
        op = self.draw(st.sampled_from(["<", "<=", ">", ">=", "==", "!="]))
        lin = self.linear(refs, const_ok=kind != "cmp2")
        if kind == "cmp2":
            rhs = self.linear(refs)
        else:
            rhs = const_lin(self.const_in_range(lin, spread=self.draw(st.sampled_from([0, 0, 0, 200]))))
            var = next((r for r in self.reals if r.name == lin.text), None)
            if op == "==" and var is not None:  # `x == c` must lie in x's range (SSC006)
                rhs = const_lin(min(max(rhs.const, var.lo), var.hi))
        text = f"{lin.text} {op} {rhs.text}"
        node = I.Cmp(expr=lin.ir(rhs), op=op, text=text)
        self.note_form(node.expr)
        return node, text

    def poly_term(self, kind: str) -> tuple[Term, str, list[tuple[str, Fraction]]]:
        """(v2) A non-linear expression: (polynomial, text, thresholds of a variable where it bends
        or where `expr OP c` flips, for boundary modes)."""
        refs = self.refs
        if self.draw(st.booleans()):  # a bare variable: its zero sets are easy to hit exactly
            v = self.draw(st.sampled_from(self.reals))
            l1 = Lin({v.name: Q(1)}, Q(0), v.name)
        else:
            l1 = self.linear(refs)
        hints: list[tuple[str, Fraction]] = []
        single = l1.text if l1.text in {v.name for v in self.reals} else None
        if kind == "square":
            return term(l1).power(2), f"({l1.text})^2", hints
        if kind == "product":
            l2 = self.linear(refs)
            if single and self.draw(st.booleans()):  # x * (x + k) and similar
                k = self.draw(_consts(-5, 5))
                l2 = Lin({single: Q(1)}, k, f"{single} + {dec(k)}" if k >= 0 else f"{single} - {dec(-k)}")
            return term(l1).times(term(l2)), f"({l1.text}) * ({l2.text})", hints
        if kind == "minmax":
            fn = self.draw(st.sampled_from(["min", "max"]))
            l2 = self.linear(refs)
            return Term.call(fn, [term(l1), term(l2)]), f"{fn}({l1.text}, {l2.text})", hints
        k = self.draw(_consts(-5, 5))
        if single:
            hints.append((single, k))
        inner = term(l1).plus(Term.number(k), -1)
        return Term.call("abs", [inner]), f"abs({l1.text} - ({dec(k)}))", hints

    def poly_atom(self, kind: str) -> tuple[Any, str]:
        t, text, hints = self.poly_term(kind)
        op = self.draw(st.sampled_from(["<", "<=", ">", ">=", "==", "!="]))
        c = self.draw(_consts(-20, 40))
        single = [v.name for v in self.reals if t.variables() == {v.name}]
        if single and kind in ("square", "product") and self.draw(st.booleans()):
            r = Q(self.draw(st.integers(-12, 12)), 2)  # on the zero set: c is the value at x = r
            c = _value_at(t, single[0], r)
            if (c * 100).denominator == 1:
                self.thresholds.setdefault(single[0], []).extend([r, -r])
            else:
                c = Q(0)
        for name, x in hints:
            self.thresholds.setdefault(name, []).extend([x + c, x - c])
        node = I.Cmp(expr=t.plus(Term.number(c), -1).to_ir(), op=op, text=f"{text} {op} {dec(c)}")
        return node, f"{text} {op} {dec(c)}"

    # -- allowed sets -----------------------------------------------------------------------
    def allow(self) -> tuple[I.AllowSet, str]:
        if self.draw(st.integers(0, 9)) < 2:
            return I.AllowSet(constraints=[], text="*"), "*"
        cons: list[Any] = []
        texts: list[str] = []
        for ctl in self.controls_:
            n = self.draw(st.integers(0, 2))
            for _ in range(n):
                con, t = self.constraint(ctl)
                cons.append(con)
                texts.append(t)
        if not cons:
            return I.AllowSet(constraints=[], text="*"), "*"
        text = ", ".join(texts)
        return I.AllowSet(constraints=cons, text=text), text

    def constraint(self, ctl: Any) -> tuple[Any, str]:
        name = ctl.name
        if isinstance(ctl, I.SymbolicChoice):
            form = self.draw(st.sampled_from(["==", "!=", "in", "not in"]))
            if form in ("==", "!="):
                v = self.draw(st.sampled_from(ctl.choices))
                vals = [v] if form == "==" else [c for c in ctl.choices if c != v]
                text = f"{name} {form} {v}"
            else:
                vs = self.draw(st.lists(st.sampled_from(ctl.choices), min_size=1, unique=True))
                vals = vs if form == "in" else [c for c in ctl.choices if c not in vs]
                text = f"{name} {form} {{{', '.join(vs)}}}"
            return I.Member(control=name, values=vals, text=text), text
        if isinstance(ctl, I.NumericChoice):
            form = self.draw(st.sampled_from(["==", "!=", "in", "not in", "bound", "bound", "bound"]))
            if form in ("==", "!="):
                v = self.draw(st.sampled_from(ctl.choices))
                vals = [v] if form == "==" else [c for c in ctl.choices if c != v]
                text = f"{name} {form} {dec(v)}"
                return I.Member(control=name, values=vals, text=text), text
            if form in ("in", "not in"):
                vs = self.draw(st.lists(st.sampled_from(ctl.choices), min_size=1, unique=True))
                vals = vs if form == "in" else [c for c in ctl.choices if c not in vs]
                text = f"{name} {form} {{{', '.join(dec(v) for v in vs)}}}"
                return I.Member(control=name, values=vals, text=text), text
        # a bound: constant or moving with the mode
        op = self.draw(st.sampled_from(["<", "<=", ">", ">="]))
        if self.v2 and self.draw(st.integers(0, 2)) == 0:
            t, text, _ = self.poly_term(self.draw(st.sampled_from(["square", "product", "minmax", "abs"])))
            scale = self.draw(st.sampled_from([Q(1), Q(1, 4), Q(-1, 2)]))
            t = t.scaled(scale)
            text = f"{dec(scale)} * {text}" if scale != 1 else text
            bound_ir = t.to_ir()
            return I.Bound(control=name, op=op, bound=bound_ir, text=f"{name} {op} {text}"), f"{name} {op} {text}"
        if self.draw(st.booleans()):
            bound = self.linear(self.refs)
        else:
            lo, hi = (min(ctl.choices), max(ctl.choices)) if isinstance(ctl, I.NumericChoice) else (ctl.lo, ctl.hi)
            bound = const_lin(self.draw(st.sampled_from(sorted({lo, hi, (lo + hi) / 2 if ((lo + hi) / 2 * 100).denominator == 1 else lo}))))
        if isinstance(ctl, I.Interval) and not bound.coeffs and self.draw(st.integers(0, 4)) == 0:
            v = self.draw(st.sampled_from([ctl.lo, ctl.hi]))
            text = f"{name} == {dec(v)}"
            return I.Bound(control=name, op="==", bound=I.Linear(const=v), text=text), text
        b_ir = bound.ir()
        for v in getattr(ctl, "choices", [None]):
            if v is not None:
                self.note_form(I.Linear(coeffs={k: -c for k, c in b_ir.coeffs.items()}, const=v - b_ir.const))
        if len(b_ir.coeffs) >= 1 and isinstance(ctl, I.Interval):
            self.note_form(I.Linear(coeffs=dict(b_ir.coeffs), const=b_ir.const - ctl.lo))
            self.note_form(I.Linear(coeffs=dict(b_ir.coeffs), const=b_ir.const - ctl.hi))
        if self.draw(st.booleans()):
            text = f"{name} {op} {bound.text}"
        else:  # written the other way round: `bound OP' name`
            flipped = {"<": ">", "<=": ">=", ">": "<", ">=": "<="}[op]
            text = f"{bound.text} {flipped} {name}"
        return I.Bound(control=name, op=op, bound=b_ir, text=text), text

    def fallback(self) -> tuple[I.Fallback, str]:
        vals: dict[str, Any] = {}
        texts = []
        for ctl in self.controls_:
            if isinstance(ctl, I.Interval):
                v = self.draw(st.sampled_from([ctl.lo, ctl.hi]))
                texts.append(f"{ctl.name} = {dec(v)}")
            else:
                v = self.draw(st.sampled_from(ctl.choices))
                texts.append(f"{ctl.name} = {v if isinstance(v, str) else dec(v)}")
            vals[ctl.name] = v
        return I.Fallback(values=vals), ", ".join(texts)

    def require_constraint(self) -> tuple[Any, str]:
        ctl = self.draw(st.sampled_from(self.controls_))
        if isinstance(ctl, I.SymbolicChoice):
            v = self.draw(st.sampled_from(ctl.choices))
            eq = self.draw(st.booleans())
            text = f"{ctl.name} {'==' if eq else '!='} {v}"
            vals = [v] if eq else [c for c in ctl.choices if c != v]
            return I.CtlIn(control=ctl.name, values=vals, text=text), text
        op = self.draw(st.sampled_from(["<", "<=", ">", ">="]))
        lo, hi = (min(ctl.choices), max(ctl.choices)) if isinstance(ctl, I.NumericChoice) else (ctl.lo, ctl.hi)
        b = self.draw(st.sampled_from([lo, hi]))
        text = f"{ctl.name} {op} {dec(b)}"
        return I.CtlCmp(control=ctl.name, op=op, bound=I.Linear(const=b), text=text), text


@st.composite
def rulesets(draw: Any, max_rules: int = 6, depth: int = 2, v2: bool = False) -> GeneratedRuleset:
    """A random rule file as IR and as text (see the module doc). With `v2`, also the constructs of
    grammar version 2: products, powers, min/max/abs (in guards and in allowed-set bounds) and
    named predicates."""
    b = _Builder(draw, v2)
    mode = b.mode()
    b.reals = [v for v in mode if isinstance(v, I.RealVar)]
    b.enums = [v for v in mode if isinstance(v, I.EnumVar)]
    b.controls_ = b.controls()
    lines = [f'ruleset gen "a generated rule file"', "", "mode {"]
    for v in mode:
        if isinstance(v, I.RealVar):
            lines.append(f"  {v.name} : real [{dec(v.lo)}, {dec(v.hi)}]")
        else:
            lines.append(f"  {v.name} : {{{', '.join(v.members)}}}")
    lines += ["}", ""]
    for c in b.controls_:
        if isinstance(c, I.Interval):
            lines.append(f"{c.role} {c.name} : real [{dec(c.lo)}, {dec(c.hi)}]")
        elif isinstance(c, I.NumericChoice):
            lines.append(f"action {c.name} : {{{', '.join(dec(v) for v in c.choices)}}}")
        else:
            lines.append(f"action {c.name} : {{{', '.join(c.choices)}}}")
    # lets over the real variables: usable in every later expression, inlined in the IR
    b.refs = [(v.name, Lin({v.name: Q(1)}, Q(0), v.name)) for v in b.reals]
    lets: list[I.Let] = []
    for k in range(draw(st.integers(0, 2))):
        lin = b.linear(b.refs)
        name = f"z{k}"
        lets.append(I.Let(name=name, expr=lin.ir(), text=lin.text))
        lines.append(f"let {name} = {lin.text}")
        b.refs.append((name, Lin(lin.coeffs, lin.const, name)))
    if v2:
        for k in range(draw(st.integers(0, 2))):
            p, t = b.pred(1)
            name = f"w{k}"
            lets.append(I.Let(name=name, pred=p, text=t))
            lines.append(f"let {name} = {t}")
            b.plets.append((name, p))
    assumes: list[I.Assume] = []
    for _ in range(draw(st.integers(0, 2))):
        p, t = b.pred(1)
        assumes.append(I.Assume(pred=p))
        lines.append(f"assume {t}")
    forbids: list[I.Forbid] = []
    if v2:
        for k in range(draw(st.integers(0, 2))):
            ctl = draw(st.sampled_from(b.controls_))
            p, t = b.pred(1)
            if isinstance(ctl, I.SymbolicChoice) or (isinstance(ctl, I.NumericChoice) and draw(st.booleans())):
                vs = draw(st.lists(st.sampled_from(ctl.choices), min_size=1, unique=True))
                kept = [c for c in ctl.choices if c not in vs]
                shown = ", ".join(v if isinstance(v, str) else dec(v) for v in vs)
                con, ct = I.Member(control=ctl.name, values=kept), f"{ctl.name} in {{{shown}}}"
            else:
                op = draw(st.sampled_from(["<", "<=", ">", ">="]))
                bound = b.linear(b.refs)
                con = I.Bound(control=ctl.name, op=I.NEGATED[op], bound=bound.ir())
                ct = f"{ctl.name} {op} {bound.text}"
            forbids.append(I.Forbid(name=f"f{k}", when=p, allow=I.AllowSet(constraints=[con])))
            lines.append(f"forbid f{k}: {ct} when {t}")
    lines.append("")
    rules: list[I.Rule] = []
    for k in range(draw(st.integers(0, max_rules))):
        p, t = b.pred(depth)
        allow, at = b.allow()
        desc = draw(st.one_of(st.none(), st.just(f"rule number {k}")))
        rules.append(I.Rule(name=f"r{k}", description=desc, when=p, allow=allow))
        lines.append(f'rule r{k}{f" {chr(34)}{desc}{chr(34)}" if desc else ""}:')
        lines.append(f"  when {t}")
        lines.append(f"  allow {at}")
        lines.append("")
    otherwise = None
    if draw(st.booleans()):
        allow, at = b.allow()
        otherwise = I.Otherwise(allow=allow)
        lines.append(f"otherwise allow {at}")
    fb, ft = b.fallback()
    lines.append(f"fallback {ft}")
    requires: list[I.Require] = []
    for k in range(draw(st.integers(0, 2))):
        p, t = b.pred(1)
        con, ct = b.require_constraint()
        requires.append(I.Require(name=f"q{k}", pred=p, constraint=con))
        lines.append(f"require q{k}: ({t}) => {ct}")
    ir = I.RulesetIR(
        name="gen",
        description="a generated rule file",
        mode=mode,
        controls=b.controls_,
        lets=lets,
        assumes=assumes,
        rules=rules,
        otherwise=otherwise,
        fallback=fb,
        requires=requires,
        forbids=forbids,
    )
    return GeneratedRuleset(ir=ir, text="\n".join(lines) + "\n", thresholds=b.thresholds, forms=b.forms)

