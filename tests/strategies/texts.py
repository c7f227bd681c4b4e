"""Random rule files as text only, in the layouts people type (see `tests.strategies`).

`ruleset_text()` draws a valid file over one fixed mode space (HEADER): random spacing and line
breaks, redundant parentheses, comments between `when` and `allow`, numbers written as `1e-1` or
`-0.25`, division by constants, chains, `=>`, lets, assumptions and requirements; `text_mode()`
draws modes for HEADER's space, with boundary and out-of-space values. `nested_files()` draws files
of heavily overlapping rules (half-planes over two variables in six directions, enumerations,
disjunctions) over another fixed space (NESTED_HEAD), the shape where the analyses' prefix
reduction has to agree with checking each rule on its own.
"""

from __future__ import annotations

from hypothesis import strategies as st

HEADER = """ruleset random_{tag}
mode {{
  x : real [-10, 10]
  y : real [0, 5]
  light : {{red, yellow, green}}
}}
action throttle : {{1.0, 0.5, 0.0, -0.5, -1.0}}
param speed : real [0, 15]
let gap = x - 2 * y
"""

REALS = ["x", "y", "gap"]
NUMBERS = ["0", "1", "2.5", "-3", "0.1", "4", "1e-1", "-0.25"]
MEMBERS = ["red", "yellow", "green"]
CHOICES = ["1.0", "0.5", "0.0", "-0.5", "-1.0"]
SPACES = st.sampled_from([" ", "  ", "\n  ", " "])


def _paren(s: str) -> st.SearchStrategy[str]:
    return st.sampled_from([s, f"({s})"])


@st.composite
def linear(draw, depth: int = 2) -> str:
    if depth == 0 or draw(st.booleans()):
        return draw(st.sampled_from(REALS + NUMBERS))
    a = draw(linear(depth - 1))
    kind = draw(st.sampled_from(["+", "-", "*", "/", "neg"]))
    if kind == "neg":
        return f"-({a})"
    if kind == "*":
        return f"{draw(st.sampled_from(NUMBERS))} * ({a})"
    if kind == "/":
        return f"({a}) / {draw(st.sampled_from(['2', '4', '0.5', '-5']))}"
    b = draw(linear(depth - 1))
    return f"{a} {kind} {draw(_paren(b))}"


@st.composite
def atom(draw) -> str:
    kind = draw(st.sampled_from(["cmp", "chain", "enum", "in", "bool"]))
    op = st.sampled_from(["<", "<=", ">", ">=", "==", "!="])
    if kind == "cmp":
        return f"{draw(linear())} {draw(op)} {draw(linear())}"
    if kind == "chain":
        return f"{draw(st.sampled_from(NUMBERS))} <= {draw(st.sampled_from(REALS))} < {draw(st.sampled_from(NUMBERS))}"
    if kind == "enum":
        return f"light {draw(st.sampled_from(['==', '!=']))} {draw(st.sampled_from(MEMBERS))}"
    if kind == "in":
        members = draw(st.lists(st.sampled_from(MEMBERS), min_size=1, max_size=3, unique=True))
        return f"light {draw(st.sampled_from(['in', 'not in']))} {{{', '.join(members)}}}"
    return draw(st.sampled_from(["true", "false"]))


@st.composite
def pred(draw, depth: int = 2) -> str:
    if depth == 0 or draw(st.booleans()):
        return draw(atom())
    kind = draw(st.sampled_from(["and", "or", "not", "=>"]))
    a = draw(pred(depth - 1))
    if kind == "not":
        return f"not ({a})"
    b = draw(pred(depth - 1))
    return f"({a}) {kind}{draw(SPACES)}{draw(_paren(b))}"


@st.composite
def allowed(draw) -> str:
    if draw(st.integers(0, 4)) == 0:
        return "*"
    parts = []
    if draw(st.booleans()):
        chosen = draw(st.lists(st.sampled_from(CHOICES), min_size=1, max_size=4, unique=True))
        parts.append(f"throttle {draw(st.sampled_from(['in', 'not in']))} {{{', '.join(chosen)}}}")
    else:
        parts.append(f"throttle {draw(st.sampled_from(['<=', '>=', '<', '>']))} {draw(st.sampled_from(['0', '0.5', '-0.5', 'x / 20']))}")
    if draw(st.booleans()):
        parts.append(f"speed {draw(st.sampled_from(['<=', '>=']))} {draw(st.sampled_from(['5', '10', 'y + 1', '2 * y']))}")
    return ", ".join(parts)


def _lowers(text: str) -> bool:
    from numerla_dsl.frontend import check

    return check(text)[0] is not None


def ruleset_text() -> st.SearchStrategy[str]:
    """A random rule file that has no front-end errors (rarely, `C == y` with C outside y's range
    is drawn: SSC006; those are filtered out)."""
    return _ruleset_text().filter(_lowers)


@st.composite
def _ruleset_text(draw) -> str:
    lines = [HEADER.format(tag=draw(st.integers(0, 99)))]
    if draw(st.booleans()):
        lines.append(f"assume {draw(pred(1))}  # an assumption\n")
    for i in range(draw(st.integers(1, 5))):
        comment = draw(st.sampled_from(["", "  # why\n", "\n# before the allow\n"]))
        lines.append(f"rule r{i}:{draw(SPACES)}when {draw(pred())}{comment}{draw(SPACES)}allow {draw(allowed())}\n")
    if draw(st.booleans()):
        lines.append(f"otherwise allow {draw(allowed())}\n")
    lines.append(f"fallback throttle = {draw(st.sampled_from(CHOICES))}, speed = {draw(st.sampled_from(['0', '7.5']))}\n")
    if draw(st.booleans()):
        lines.append(f"require safe: {draw(pred(1))} => throttle <= 1\n")
    return "".join(lines)


@st.composite
def text_mode(draw) -> dict:
    """A mode for HEADER's mode space, with boundary values and, sometimes, out-of-space ones."""
    def real(lo: float, hi: float) -> st.SearchStrategy[float]:
        return st.one_of(
            st.sampled_from([lo, hi, 0.0, 2.5, 0.1, 1.0, (lo + hi) / 2]),
            st.floats(lo, hi, allow_nan=False),
            st.sampled_from([lo - 1, hi + 1, float("nan")]) if draw(st.integers(0, 9)) == 0 else st.floats(lo, hi),
        )

    return {
        "x": draw(real(-10, 10)),
        "y": draw(real(0, 5)),
        "light": draw(st.sampled_from(MEMBERS + (["blue"] if draw(st.integers(0, 19)) == 0 else []))),
    }


# -- files of nested, heavily overlapping rules (the analyses' prefix reduction) ------------------

NESTED_HEAD = """ruleset nested
mode {
  x : real [0, 10]
  y : real [0, 10]
  c : {a, b, d}
}
action u : {0, 1, 2}
"""
NESTED_DIRECTIONS = ["x", "y", "x + 2 * y", "2 * x + 4 * y", "x - y", "-x"]
NESTED_OPS = ["<", "<=", ">", ">="]


@st.composite
def nested_atoms(draw) -> str:
    if draw(st.integers(0, 4)) == 0:
        return draw(st.sampled_from(["c == a", "c != d", "c in {a, b}", "c in {b, d}", "c == b"]))
    k = draw(st.integers(-4, 30))
    return f"{draw(st.sampled_from(NESTED_DIRECTIONS))} {draw(st.sampled_from(NESTED_OPS))} {k / 2}"


@st.composite
def nested_guards(draw) -> str:
    conj = " and ".join(draw(st.lists(nested_atoms(), min_size=1, max_size=3)))
    if draw(st.integers(0, 5)) == 0:
        return f"({conj}) or {draw(nested_atoms())}"
    return conj


@st.composite
def nested_files(draw) -> str:
    lines = [NESTED_HEAD]
    if draw(st.booleans()):
        lines.append(f"assume {draw(nested_atoms())}")
    for i in range(draw(st.integers(2, 12))):
        allow = draw(st.sampled_from(["*", "u <= 1", "u == 0", "u in {1, 2}"]))
        lines.append(f"rule r{i}: when {draw(nested_guards())} allow {allow}")
    if draw(st.booleans()):
        lines.append("otherwise allow u == 0")
    lines.append("fallback u = 0")
    if draw(st.booleans()):
        lines.append(f"require q: {draw(nested_atoms())} => u <= 1")
    return "\n".join(lines) + "\n"
