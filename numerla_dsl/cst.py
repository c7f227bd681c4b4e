"""The concrete syntax tree: what the parser builds, with a source span on every node.

The CST stays close to the text (lets unresolved, comparisons unnormalised, sums as written) so
that the formatter can print it back and the front end can point diagnostics at exact places.
`numerla_dsl.lower` checks it and turns it into the IR.

The nodes are values: compared and hashed by their fields, never changed after they are built
(`dataclasses.replace` makes a changed copy). They are not declared `frozen` only because a frozen
dataclass's `__init__` sets each field through `object.__setattr__`, which made building them 4
times slower, a third of a clean file's parse (issue 20).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Union

from numerla_dsl import ir


@dataclass(slots=True, unsafe_hash=True)
class Span:
    """1-based line/column, end_column past the last char; `start`/`end` are character offsets."""

    line: int
    column: int
    end_line: int
    end_column: int
    start: int
    end: int

    def to_ir(self) -> ir.Span:
        return ir.Span.trusted(
            line=self.line, column=self.column, end_line=self.end_line, end_column=self.end_column
        )

    def cover(self, other: "Span") -> "Span":
        first, last = (self, other) if self.start <= other.start else (other, self)
        return Span(first.line, first.column, last.end_line, last.end_column, first.start, last.end)


# ---------------------------------------------------------------------------------------------
# Leaves
# ---------------------------------------------------------------------------------------------


@dataclass(slots=True, unsafe_hash=True)
class Name:
    text: str
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class SignedNumber:
    """A number literal with its optional sign, as written (the value is exact)."""

    text: str
    span: Span

    @property
    def value(self) -> Fraction:
        return Fraction(self.text.replace(" ", ""))


SetItem = Union[Name, SignedNumber]


@dataclass(slots=True, unsafe_hash=True)
class SetLit:
    items: list[SetItem]
    span: Span


# ---------------------------------------------------------------------------------------------
# Linear expressions
# ---------------------------------------------------------------------------------------------


@dataclass(slots=True, unsafe_hash=True)
class Number:
    text: str
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class Ref:
    name: str
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class Signed:
    """Unary `-x` or `+x`."""

    sign: str
    arg: "Expr"
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class Sum:
    """`first (+|-) t1 (+|-) t2 ...`, flattened so that long sums do not nest."""

    first: "Expr"
    rest: list[tuple[str, "Expr"]]
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class Product:
    """`first (*|/) f1 ...`, flattened like `Sum`."""

    first: "Expr"
    rest: list[tuple[str, "Expr"]]
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class Power:
    """(v2) `base ^ exponent`, the exponent a number literal (a whole number, checked in lowering)."""

    base: "Expr"
    exponent: Number
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class Call:
    """(v2) `name(arg, ...)`: `min`, `max`, `abs` (any other name is reported by the front end)."""

    name: Name
    args: list["Pred"]
    span: Span


Expr = Union[Number, Ref, Signed, Sum, Product, Power, Call]


# ---------------------------------------------------------------------------------------------
# Predicates
# ---------------------------------------------------------------------------------------------


@dataclass(slots=True, unsafe_hash=True)
class BoolLit:
    value: bool
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class Compare:
    """`e0 op0 e1 op1 e2 ...` (a chain when there are several operators)."""

    operands: list[Expr]
    ops: list[Name]  # the operator tokens, with their spans
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class Membership:
    subject: Expr
    negated: bool
    items: SetLit
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class NotP:
    arg: "Pred"
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class AndP:
    args: list["Pred"]
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class OrP:
    args: list["Pred"]
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class Implies:
    left: "Pred"
    right: "Pred"
    span: Span


# (v2) Predicates and expressions share the grammar: a bare expression is a predicate atom (a named
# predicate's use), and parentheses or a call argument may hold a predicate. The front end checks
# which is which.
Pred = Union[BoolLit, Compare, Membership, NotP, AndP, OrP, Implies, Expr]
PRED_NODES = (BoolLit, Compare, Membership, NotP, AndP, OrP, Implies)


# ---------------------------------------------------------------------------------------------
# Items
# ---------------------------------------------------------------------------------------------


@dataclass(slots=True, unsafe_hash=True)
class RealDomain:
    lo: SignedNumber
    hi: SignedNumber
    span: Span


Domain = Union[RealDomain, SetLit]


@dataclass(slots=True, unsafe_hash=True)
class RulesetDecl:
    name: Name
    description: str | None
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class ModeVarDecl:
    name: Name
    domain: Domain
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class ModeDecl:
    vars: list[ModeVarDecl]
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class ControlDecl:
    role: str  # "action" | "param"
    name: Name
    domain: Domain
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class LetDecl:
    name: Name
    expr: Pred  # an expression (a numeric let) or a predicate (v2: a named predicate)
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class AssumeDecl:
    pred: Pred
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class AllowAll:
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class AllowList:
    constraints: list[Pred]  # each a Compare or a Membership
    span: Span


Allowed = Union[AllowAll, AllowList]


@dataclass(slots=True, unsafe_hash=True)
class FamilyIndex:
    """(v2) `k in LO..HI` of a rule family (both ends included)."""

    name: Name
    lo: SignedNumber
    hi: SignedNumber
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class RuleDecl:
    name: Name
    description: str | None
    when: Pred
    allow: Allowed
    span: Span
    family: list[FamilyIndex] | None = None  # (v2) `rule band[k in 0..19]: ...`


@dataclass(slots=True, unsafe_hash=True)
class OtherwiseDecl:
    allow: Allowed
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class FallbackItem:
    name: Name
    value: SetItem
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class FallbackDecl:
    items: list[FallbackItem]
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class ForbidDecl:
    """(v2) `forbid NAME ["desc"]: CONSTRAINT, ... [when PRED]`."""

    name: Name
    description: str | None
    constraints: list[Pred]  # each a Compare or a Membership about one control: what is forbidden
    when: Pred | None  # None: everywhere
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class RequireDecl:
    name: Name
    pred: Pred
    span: Span


# ---------------------------------------------------------------------------------------------
# The safety model (lowered by numerla_dsl/lower_dynamics.py)
# ---------------------------------------------------------------------------------------------


@dataclass(slots=True, unsafe_hash=True)
class DynIf:
    """`if COND then A else B` in a dynamics expression."""

    cond: Pred
    then: "DynExpr"
    other: "DynExpr"
    span: Span


DynExpr = Union[Expr, DynIf]


@dataclass(slots=True, unsafe_hash=True)
class DynInput:
    """`NAME : real [LO, HI]` or `NAME : {A, B}`: a nondeterministic input, drawn afresh each step."""

    name: Name
    domain: Domain
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class DynDef:
    """`NAME = EXPR`: a local definition (`dt = 0.1` sets the step)."""

    name: Name
    expr: DynExpr
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class DynNext:
    """`VAR' = EXPR`: the next value of a mode variable."""

    name: Name
    expr: DynExpr
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class DynNextIn:
    """`VAR' in {A, B}`: the next value of an enumerated mode variable is any of these members."""

    name: Name
    items: SetLit
    span: Span


DynEntry = Union[DynInput, DynDef, DynNext, DynNextIn]


@dataclass(slots=True, unsafe_hash=True)
class DynamicsDecl:
    entries: list[DynEntry]
    span: Span


@dataclass(slots=True, unsafe_hash=True)
class StateDecl:
    """`init PRED`, `hazard PRED`, `safe PRED` or `invariant NAME: PRED`."""

    kind: str  # "init" | "hazard" | "safe" | "invariant"
    name: Name | None
    pred: Pred
    span: Span


SAFETY_ITEMS = (DynamicsDecl, StateDecl)

Item = Union[
    RulesetDecl,
    ModeDecl,
    ControlDecl,
    LetDecl,
    AssumeDecl,
    RuleDecl,
    OtherwiseDecl,
    FallbackDecl,
    RequireDecl,
    DynamicsDecl,
    StateDecl,
]


@dataclass(slots=True, unsafe_hash=True)
class Comment:
    text: str  # including the leading '#'
    span: Span
    own_line: bool  # nothing but whitespace before it on its line


@dataclass(slots=True)
class Module:
    """A whole file: the items that parsed (broken items are left out) and every comment."""

    items: list[Item] = field(default_factory=list)
    comments: list[Comment] = field(default_factory=list)
