"""The IR of a rule file's safety model: `dynamics`, `init`, `hazard` / `safe` and `invariant`.

It sits next to the ruleset's IR (`numerla_dsl.ir`), not inside it: the compiled function and the
interpreter never need it, and `numerla_dsl.lower_dynamics` builds it from the same CST after the
ruleset has lowered. `numerla_dsl.verify` turns it into Z3 terms; `runtime.applications.conform` evaluates it
on observed transitions.

Conventions (the consumers rely on them):

* Numbers are exact rationals (`Fraction`). `dt` and every local definition of the `dynamics` block
  are inlined, so a `Term` refers only to mode variables, controls (their chosen values) and inputs.
* A `Term` is real-valued unless it stands for an enumerated value; then it is the member's index
  in the declaration order of the enumeration it belongs to (the encoding `analysis/smt.py` and the
  compiled function use), built from `EnumConst`, enumerated `Var`s and `Ite`.
* `min`, `max` and `abs` are `Ite`s; polynomial terms (`v * v`) are `Mul`s; there is no division
  by a term that depends on the state (a constant divisor is a `Num` factor).
* Every `StatePred` holds only mode variables (lets inlined): it is a set of modes.
* A mode variable without an update is free: its next value is any value in its declared range.
* Inputs are drawn afresh at every update step, also between two decisions (`hold` > 1).
"""

from __future__ import annotations

from fractions import Fraction
from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field

from numerla_dsl.ir import CmpOp, Span

Q = Fraction


class _Node(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


# ----------------------------------------------------------------------------------------------
# Terms and conditions
# ----------------------------------------------------------------------------------------------


class Num(_Node):
    kind: Literal["num"] = "num"
    value: Q


class EnumConst(_Node):
    """A member of an enumeration, as its index."""

    kind: Literal["enum_const"] = "enum_const"
    index: int


class Var(_Node):
    """A mode variable (this step's value), a control (the chosen value) or an input."""

    kind: Literal["var"] = "var"
    name: str
    role: Literal["mode", "control", "input"]


class Add(_Node):
    kind: Literal["add"] = "add"
    args: list["Term"]


class Mul(_Node):
    kind: Literal["mul"] = "mul"
    args: list["Term"]


class Ite(_Node):
    """`if cond then then else other`."""

    kind: Literal["ite"] = "ite"
    cond: "Cond"
    then: "Term"
    other: "Term"


Term = Annotated[Union[Num, EnumConst, Var, Add, Mul, Ite], Field(discriminator="kind")]


class Compare(_Node):
    """`left OP right` between real terms."""

    kind: Literal["compare"] = "compare"
    left: Term
    op: CmpOp
    right: Term


class EnumIs(_Node):
    """The enumerated term takes one of the member indices."""

    kind: Literal["enum_is"] = "enum_is"
    term: Term
    indices: list[int]


class Bool(_Node):
    kind: Literal["bool"] = "bool"
    value: bool


class All(_Node):
    kind: Literal["all"] = "all"
    args: list["Cond"]


class Any_(_Node):
    kind: Literal["any"] = "any"
    args: list["Cond"]


class Neg(_Node):
    kind: Literal["neg"] = "neg"
    arg: "Cond"


Cond = Annotated[Union[Compare, EnumIs, Bool, All, Any_, Neg], Field(discriminator="kind")]

for _model in (Add, Mul, Ite, Compare, EnumIs, All, Any_, Neg):
    _model.model_rebuild()


# ----------------------------------------------------------------------------------------------
# The model
# ----------------------------------------------------------------------------------------------


class RealInput(_Node):
    """`NAME : real [LO, HI]`: a bounded disturbance, drawn afresh every step."""

    kind: Literal["real"] = "real"
    name: str
    lo: Q
    hi: Q
    span: Span | None = None


class ChoiceInput(_Node):
    """`NAME : {A, B, ...}`: a choice among names, made afresh every step."""

    kind: Literal["choice"] = "choice"
    name: str
    members: list[str]
    span: Span | None = None


Input = Annotated[Union[RealInput, ChoiceInput], Field(discriminator="kind")]


class Update(_Node):
    """`VAR' = term` (members is None) or `VAR' in {members}` (term is None, member indices)."""

    var: str
    term: Term | None = None
    members: list[int] | None = None
    span: Span | None = None
    text: str | None = None


class Dynamics(_Node):
    """One update step of `dt` seconds; the ruleset decides every `hold` steps (the action is held in
    between, and the hazard is checked after every step: the simulator's substeps)."""

    dt: Q
    hold: int = 1
    inputs: list[Input] = Field(default_factory=list)
    updates: list[Update] = Field(default_factory=list)
    span: Span | None = None


class StatePred(_Node):
    """A set of modes: `init`, `hazard`, `safe` or one named `invariant`."""

    kind: Literal["init", "hazard", "safe", "invariant"]
    name: str | None = None
    cond: Cond
    span: Span | None = None
    text: str | None = None


class SafetyModel(_Node):
    dynamics: Dynamics | None = None
    init: list[StatePred] = Field(default_factory=list)
    hazard: list[StatePred] = Field(default_factory=list)  # the union is the hazard
    safe: list[StatePred] = Field(default_factory=list)  # the intersection is the safe set
    invariants: list[StatePred] = Field(default_factory=list)  # the intersection is the invariant

    @property
    def empty(self) -> bool:
        return self.dynamics is None and not (self.init or self.hazard or self.safe or self.invariants)
