"""Front-end checks SSC002..SSC008 and lowering of the CST to the IR (`numerla_dsl.ir`).

Every check reports and carries on, so one file gives all its front-end errors: a broken
expression lowers to `None`, which silently poisons only the item it belongs to. The IR is
built only when there are no errors. Numbers are exact: `Fraction` of the decimal text, never a
float. The conventions of the IR (lets inlined, `expr OP 0`, complements for `!=` / `not in` on
enumerations, `=>` as `Or(Not a, b)`, chains as `And`) are applied here; see `ir.py`.
"""


from numerla_dsl.lower.lowerer import Lowerer, lower_module
from numerla_dsl.lower.scope import MAX_DIGITS, MAX_EXPONENT, MAX_INSTANCES

__all__ = ["MAX_DIGITS", "MAX_EXPONENT", "MAX_INSTANCES", "Lowerer", "lower_module"]
