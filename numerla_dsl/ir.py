"""The intermediate representation (IR) of a compiled rule file.

The IR is the hinge of the pipeline: the front end (text -> CST -> IR) produces it, the compiled SSC
function and the reference interpreter evaluate it, the Z3 analyses translate it to SMT, and
`numerla compile` prints it as JSON. It is plain data (pydantic models) so that loading the JSON gives
back the same function.

Conventions that every consumer relies on:

* Numbers are exact rationals (`fractions.Fraction`), serialised as the string "p/q".
* `let`s are already inlined: every `Linear` refers to real mode variables only (a named
  predicate, `let p = x > 1 and ...`, is inlined as its predicate; `lets` keeps both kinds for
  reference).
* (v2) Where an expression is not linear it is a `Poly` (monomials over real mode variables and
  `min` / `max` / `abs` calls); `Expr = Linear | Poly`. `numerla_dsl.nonlinear` evaluates both.
* A comparison is normalised to `expr OP 0` (`Cmp`), so `x < y` becomes `x - y < 0`.
* `x != A` and `x not in {..}` on an enumeration are lowered to `EnumIn` with the complement set.
* `a => b` is lowered to `Or(Not(a), b)`; chained comparisons to `And` of `Cmp`s.
* Every predicate node keeps the source `span` and `text` it came from, for `explain` and diagnostics.
* Enumerated values are encoded as their member index (declaration order) in vectors and batches.
"""

from __future__ import annotations

import operator
from fractions import Fraction
from typing import Annotated, Any, Callable, ClassVar, Literal, Union

from pydantic import BaseModel, ConfigDict, Field

IR_VERSION = "1"

Q = Fraction
CmpOp = Literal["<", "<=", ">", ">=", "==", "!="]
BoundOp = Literal["<", "<=", ">", ">=", "=="]

# The comparison operators by their spelling, and the two rewrites every layer needs.
COMPARE = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge, "==": operator.eq, "!=": operator.ne}
NEGATED = {"<": ">=", "<=": ">", ">": "<=", ">=": "<", "==": "!=", "!=": "=="}  # not (a OP b): a NEGATED[OP] b
FLIPPED = {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "==": "==", "!=": "!="}  # a OP b: b FLIPPED[OP] a


class _Node(BaseModel):
    # defer_build: a class's validator is built on its first validation (and the forward
    # references `Pred`, `Expr` resolved then), not at import: the lowering builds its nodes
    # without validating (`trusted`), so a lint builds few of them (24 ms of every start-up).
    model_config = ConfigDict(frozen=True, extra="forbid", defer_build=True)

    # `Cmp.trusted(expr=..., op=...)`: the node built without validation, from values the caller
    # vouches for (the front end's lowering: see `_trusted`). Set on every node class below.
    trusted: ClassVar[Callable[..., Any]]


class Span(_Node):
    """A 1-based, inclusive-start / exclusive-end source region (end_column points past the last char)."""

    line: int
    column: int
    end_line: int
    end_column: int


# ----------------------------------------------------------------------------------------------
# Mode space
# ----------------------------------------------------------------------------------------------


class RealVar(_Node):
    kind: Literal["real"] = "real"
    name: str
    lo: Q
    hi: Q
    span: Span | None = None


class EnumVar(_Node):
    kind: Literal["enum"] = "enum"
    name: str
    members: list[str]
    span: Span | None = None


ModeVar = Annotated[Union[RealVar, EnumVar], Field(discriminator="kind")]


# ----------------------------------------------------------------------------------------------
# Controls: actions and params
# ----------------------------------------------------------------------------------------------


class NumericChoice(_Node):
    """`action NAME : {N1, N2, ...}`: the order written is the action index."""

    kind: Literal["numeric_choice"] = "numeric_choice"
    role: Literal["action", "param"] = "action"
    name: str
    choices: list[Q]
    span: Span | None = None


class SymbolicChoice(_Node):
    """`action NAME : {A, B, ...}` (for example highway-env's LANE_LEFT, IDLE, ...)."""

    kind: Literal["symbolic_choice"] = "symbolic_choice"
    role: Literal["action", "param"] = "action"
    name: str
    choices: list[str]
    span: Span | None = None


class Interval(_Node):
    """`action NAME : real [LO, HI]` or `param NAME : real [LO, HI]`."""

    kind: Literal["interval"] = "interval"
    role: Literal["action", "param"] = "action"
    name: str
    lo: Q
    hi: Q
    span: Span | None = None


Control = Annotated[Union[NumericChoice, SymbolicChoice, Interval], Field(discriminator="kind")]


# ----------------------------------------------------------------------------------------------
# Expressions and predicates
# ----------------------------------------------------------------------------------------------


class Linear(_Node):
    """sum(coeffs[v] * v) + const over real mode variables (lets inlined)."""

    coeffs: dict[str, Q] = Field(default_factory=dict)
    const: Q = Fraction(0)


class Call(_Node):
    """(v2) `min(a, b, ...)`, `max(a, b, ...)` (two or more arguments) or `abs(a)` (one)."""

    kind: Literal["call"] = "call"
    fn: Literal["min", "max", "abs"]
    args: list["Poly"]


# A factor of a monomial: a real mode variable (by name) or a call.
Factor = Union[str, Call]


class Monomial(_Node):
    """(v2) `coeff * f1 * f2 * ...`: at least one factor; a power repeats its factor (`v^2` is
    `[v, v]`); factors in canonical order (names sorted, then calls by their JSON)."""

    coeff: Q
    factors: list[Factor]


class Poly(_Node):
    """(v2) sum(monomials) + const: a polynomial over real mode variables and min/max/abs calls.

    The front end emits a `Poly` only where an expression is not linear (a product of two
    mode-dependent factors, a power, or a call); a linear expression stays a `Linear`, so a
    version-1 file lowers to exactly the IR it always did.
    """

    kind: Literal["poly"] = "poly"
    terms: list[Monomial] = Field(default_factory=list)
    const: Q = Fraction(0)


# Every place that held a `Linear` in version 1 holds an `Expr` now.
Expr = Union[Linear, Poly]


class _Pred(_Node):
    span: Span | None = None
    text: str | None = None  # the source text this node came from, for explain and messages


class Const(_Pred):
    kind: Literal["const"] = "const"
    value: bool


class Cmp(_Pred):
    """`expr OP 0` over real mode variables."""

    kind: Literal["cmp"] = "cmp"
    expr: Expr
    op: CmpOp


class EnumIn(_Pred):
    """The enumerated mode variable `var` takes one of `members`."""

    kind: Literal["enum_in"] = "enum_in"
    var: str
    members: list[str]


class CtlCmp(_Pred):
    """`control OP bound` where bound is linear in the mode. Only inside `require` constraints."""

    kind: Literal["ctl_cmp"] = "ctl_cmp"
    control: str
    op: CmpOp
    bound: Expr


class CtlIn(_Pred):
    """The discrete control takes one of `values`. Only inside `require` constraints."""

    kind: Literal["ctl_in"] = "ctl_in"
    control: str
    values: list[Q | str]


class And(_Pred):
    kind: Literal["and"] = "and"
    args: list["Pred"]


class Or(_Pred):
    kind: Literal["or"] = "or"
    args: list["Pred"]


class Not(_Pred):
    kind: Literal["not"] = "not"
    arg: "Pred"


Pred = Annotated[
    Union[Const, Cmp, EnumIn, CtlCmp, CtlIn, And, Or, Not], Field(discriminator="kind")
]


# ----------------------------------------------------------------------------------------------
# Allowed sets
# ----------------------------------------------------------------------------------------------


class Member(_Node):
    """A discrete control restricted to `values` (`in`, `==`; `not in`/`!=` lowered to the complement)."""

    kind: Literal["member"] = "member"
    control: str
    values: list[Q | str]
    span: Span | None = None
    text: str | None = None


class Bound(_Node):
    """`control OP bound(mode)`: filters a numeric choice, or cuts an interval control."""

    kind: Literal["bound"] = "bound"
    control: str
    op: BoundOp
    bound: Expr
    span: Span | None = None
    text: str | None = None


AllowConstraint = Annotated[Union[Member, Bound], Field(discriminator="kind")]


class AllowSet(_Node):
    """`allow *` (constraints empty) or a conjunction of per-control constraints."""

    constraints: list[AllowConstraint] = Field(default_factory=list)
    span: Span | None = None
    text: str | None = None


# ----------------------------------------------------------------------------------------------
# Top-level items
# ----------------------------------------------------------------------------------------------


class Let(_Node):
    """A numeric let (`expr`), or (v2) a named predicate (`pred`, with `expr` None)."""

    name: str
    expr: Expr | None = None
    pred: "Pred | None" = None
    span: Span | None = None
    text: str | None = None


class Assume(_Node):
    pred: Pred
    span: Span | None = None


class Rule(_Node):
    name: str
    description: str | None = None
    when: Pred
    allow: AllowSet
    span: Span | None = None


class Otherwise(_Node):
    allow: AllowSet
    span: Span | None = None


class Fallback(_Node):
    """One value for every control: a choice (number or symbol) or a number inside an interval."""

    values: dict[str, Q | str]
    span: Span | None = None


class Forbid(_Node):
    """(v2) `forbid NAME: CONSTRAINT, ... when PRED`: wherever `when` holds, the allowed set of every
    decision by a rule or `otherwise` (not the fallback's) is intersected with `allow`, the
    complement of what is forbidden (each forbidden constraint complemented on its own). So no rule
    order can drop it; an intersection that leaves nothing is the fallback ("empty_set")."""

    name: str
    description: str | None = None
    when: Pred
    allow: AllowSet
    span: Span | None = None
    text: str | None = None


class Require(_Node):
    """Every allowed action, in every mode satisfying `pred` (and the assumes), satisfies `constraint`."""

    name: str
    pred: Pred
    constraint: Pred
    span: Span | None = None


class RulesetIR(_Node):
    ir_version: Literal["1"] = IR_VERSION
    name: str
    description: str | None = None
    source_path: str | None = None
    mode: list[ModeVar]
    controls: list[Control]
    lets: list[Let] = Field(default_factory=list)
    assumes: list[Assume] = Field(default_factory=list)
    rules: list[Rule] = Field(default_factory=list)
    otherwise: Otherwise | None = None
    fallback: Fallback
    requires: list[Require] = Field(default_factory=list)
    forbids: list[Forbid] = Field(default_factory=list)  # (v2)

    def mode_var(self, name: str) -> RealVar | EnumVar:
        for v in self.mode:
            if v.name == name:
                return v
        raise KeyError(name)

    def control(self, name: str) -> NumericChoice | SymbolicChoice | Interval:
        for c in self.controls:
            if c.name == name:
                return c
        raise KeyError(name)


# ----------------------------------------------------------------------------------------------
# Trusted construction
# ----------------------------------------------------------------------------------------------


_UNSET: Any = object()


def _trusted(cls: type[_Node]) -> Callable[..., Any]:
    """A constructor of `cls` that skips validation: the instance pydantic's `__init__` builds
    (the same `__dict__` in field order, defaults and default factories, `model_fields_set` the
    names given), in about 60 % of its time. pydantic's own `model_construct` is slower than
    validating (it is written for generality), hence this one. Only for values of the right types
    (`tests/numerla_dsl/test_frontend_digests.py` re-validates every node the front end builds).

    The nodes built with the same optional fields share one `model_fields_set` set: a frozen
    model's set is never changed (pydantic copies it first: `model_copy`, `copy`), and the
    collector has a third fewer objects to scan after the front end."""
    optional = [name for name, f in cls.model_fields.items() if not f.is_required()]
    required = [name for name, f in cls.model_fields.items() if f.is_required()]
    sets = [set(required) | {name for k, name in enumerate(optional) if mask >> k & 1} for mask in range(1 << len(optional))]
    env: dict[str, Any] = {"new": object.__new__, "cls": cls, "UNSET": _UNSET, "sets": sets,
                           **{f"set{k}": _slot_setter(cls, name) for k, name in enumerate(_SLOTS)}}
    params, body, entries = [], [], []
    for name, f in cls.model_fields.items():
        if f.is_required():
            params.append(name)
        else:
            bit = 1 << optional.index(name)
            params.append(f"{name}=UNSET")
            if f.default_factory is not None:
                env[f"make_{name}"] = f.default_factory
                fill = f"{name} = make_{name}()"
            else:
                env[f"default_{name}"] = f.default
                fill = f"{name} = default_{name}"
            body += [f"    if {name} is UNSET:", f"        {fill}", "    else:", f"        given |= {bit}"]
        entries.append(f"{name!r}: {name}")
    source = "\n".join([
        f"def trusted(*, {', '.join(params)}):",
        "    given = 0",
        *body,
        "    o = new(cls)",
        f"    set0(o, {{{', '.join(entries)}}})",
        "    set1(o, sets[given])",
        "    set2(o, None)",
        "    set3(o, None)",
        "    return o",
    ]) + "\n"
    exec(source, env)  # one flat function per class: a generic loop over the fields costs as much as validating
    return env["trusted"]


# The instance slots `_trusted` fills, in the order of its `set0`..`set3`.
_SLOTS = ("__dict__", "__pydantic_fields_set__", "__pydantic_extra__", "__pydantic_private__")


def _slot_setter(cls: type, name: str) -> Callable[[Any, Any], None]:
    """The `__set__` of the data descriptor that `object.__setattr__(o, name, v)` would call for
    an instance of `cls` (found the same way, first in the MRO): called directly it is the same
    store, without the frozen model's `__setattr__` or the name's lookup (0.8 -> 0.6 us a node)."""
    for klass in cls.__mro__:
        if name in vars(klass):
            return vars(klass)[name].__set__
    raise AttributeError(name)  # pragma: no cover - every pydantic model has the four slots


class _TrustedOnFirstUse:
    """`Node.trusted`, generated on its first use and then kept on the class (a plain attribute
    from then on): generating all of them at import cost 15 ms of every process's start."""

    def __get__(self, obj: object, cls: type[_Node]) -> Callable[..., Any]:
        made = _trusted(cls)
        if not cls.__subclasses__():  # (kept on a base, it would shadow this for its subclasses)
            type.__setattr__(cls, "trusted", staticmethod(made))
        return made


_Node.trusted = _TrustedOnFirstUse()  # type: ignore[assignment]

