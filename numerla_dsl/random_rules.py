"""Seeded random rule files, for the tests and the benchmarks alike (one generator, one place).

Each function gives the text of a valid rule file, the same text for the same arguments on every
machine (`random.Random(seed)`). Over the crosswalk's mode space:

* `generate(n_rules, seed)`: a table of small cells, like a large hand-written or SSCA-synthesised
  file, with a few deliberate problems (shadowed, vacuous, partly empty sets) for the analyses;
* `poly_generate(n_rules, seed)`: the same with polynomial guards (grammar version 2);
* `crosswalk_like(n_rules, seed)`: speed bands and light conditions with moving bounds, the
  workload of the compiled function's benchmark.

In the other shapes users write (the lint benchmark's, `runtime.applications.bench.lint_shapes`):

* `slabs(n)`: nested half-spaces over five variables, every earlier rule's box meeting every later one's;
* `family(n)`: one rule family `band[k in 0..n-1]` (speed bands with a stopping-distance comparison);
* `enums(n, seed)`: four enumerations (20, 8, 6 and 10 members) and one real in every guard;
* `repeated(text, n)`: a file's rules repeated (renamed) until there are at least n;
* `banded(n_rules)`: with a safety model: a car on a line approaching a wall, one rule per speed
  band, proved by a linear inductive invariant (`numerla verify`'s benchmark).

The property-based tests draw their files from the hypothesis strategies in `tests/strategies/`
instead, which shrink a failure to a small example; these are for sizes hypothesis does not reach,
and for the benchmarks, which must not depend on hypothesis.
"""

from __future__ import annotations

import random
import re

REAL_VARS = ("d_car", "v_car", "d_ped", "v_ped")
RANGES = {"d_car": (0, 120), "v_car": (0, 20), "d_ped": (-1, 20), "v_ped": (-1, 3)}
LIGHTS = ("unseen", "red", "yellow", "green")
THROTTLE = ("1.0", "0.5", "0.25", "0.0", "-0.25", "-0.5", "-1.0")


def _num(rng: random.Random, lo: float, hi: float) -> str:
    return f"{rng.uniform(lo, hi):.2f}"


def generate(n_rules: int, seed: int = 0) -> str:
    """A rule file of `n_rules` rules over the 5-variable crosswalk mode space.

    Like a large hand-written or synthesised (SSCA) table: each rule is a small cell (2-3 variables in
    intervals of 2-12 % of their range, sometimes a light condition or a two-variable comparison),
    with a few deliberate problems: 4 % shadowed (an earlier cell narrowed), 2 % vacuous, 1 % with a
    set that is empty in part of the cell (a bound moving with the mode).
    """
    rng = random.Random(seed)
    lines = [
        f"ruleset generated_{n_rules}",
        "",
        "mode {",
        *(f"  {v} : real [{RANGES[v][0]}, {RANGES[v][1]}]" for v in REAL_VARS),
        f"  light : {{{', '.join(LIGHTS)}}}",
        "}",
        "",
        f"action throttle : {{{', '.join(THROTTLE)}}}",
        "param target_speed : real [0, 15]",
        "",
        "assume light == unseen => d_ped == -1 and v_ped == -1",
        "",
    ]
    guards: list[str] = []
    for i in range(n_rules):
        kind = rng.random()
        if kind < 0.04 and guards:
            when = f"{rng.choice(guards)} and light != yellow"  # shadowed by that earlier rule
        elif kind < 0.06:
            when = rng.choice(["v_car > 25", "light == unseen and v_ped > 0", "d_car < 3 and d_car > 4"])
        else:
            conj = []
            for v in rng.sample(REAL_VARS, rng.randint(2, 3)):
                lo, hi = RANGES[v]
                w = rng.uniform(0.02, 0.12) * (hi - lo)
                a = rng.uniform(lo, hi - w)
                conj.append(f"{a:.2f} <= {v} < {a + w:.2f}")
            if rng.random() < 0.3:
                conj.append(f"light in {{{', '.join(rng.sample(LIGHTS, rng.randint(1, 2)))}}}")
            if rng.random() < 0.1:
                conj.append(f"d_car - {rng.randint(2, 6)} * v_car > {_num(rng, -60, 60)}")
            when = " and ".join(conj)
            guards.append(when)
        allow_kind = rng.random()
        if allow_kind < 0.01:
            allow = "target_speed <= d_ped"  # empty where the pedestrian is unseen (d_ped = -1)
        elif allow_kind < 0.3:
            allow = "*"
        elif allow_kind < 0.6:
            allow = f"throttle <= {rng.choice(THROTTLE)}"
        elif allow_kind < 0.8:
            allow = f"throttle in {{{', '.join(rng.sample(THROTTLE, 3))}}}, target_speed <= {rng.randint(3, 15)}"
        else:
            allow = f"target_speed <= v_car + {rng.randint(0, 5)}, throttle != 1.0"
        lines += [f"rule r{i}:", f"  when {when}", f"  allow {allow}", ""]
    lines += [
        "otherwise allow throttle <= 0",
        "",
        "fallback throttle = -1.0, target_speed = 0",
        "",
        "require no_push_on_green: light == green and d_car < 10 => throttle <= 0.5",
        "require slow_when_slow: v_car < 1 => target_speed <= 20",
        "",
    ]
    return "\n".join(lines)


def poly_generate(n_rules: int, seed: int = 0) -> str:
    """`generate` with polynomial guards (v2): a third of the cells also test a stopping distance
    (`d_car - 0.05 * v_car^2`), a product (`v_car * v_ped`) or a distance `abs(d_ped - c)`."""
    rng = random.Random(seed + 1)
    out = []
    for line in generate(n_rules, seed).split("\n"):
        if line.startswith("  when ") and rng.random() < 1 / 3:
            extra = rng.choice([f"d_car - 0.05 * v_car^2 > {_num(rng, -20, 100)}", f"v_car * v_ped < {_num(rng, -5, 60)}",
                                f"abs(d_ped - {_num(rng, 0, 20)}) < {_num(rng, 1, 10)}"])
            line = f"{line} and {extra}"
        out.append(line)
    return "\n".join(out)


def crosswalk_like(n_rules: int, seed: int = 0) -> str:
    """A crosswalk-like rule file with `n_rules` rules (deterministic for a seed)."""
    rng = random.Random(seed)
    lines = [
        f'ruleset bench{n_rules} "generated for numerla bench"',
        "mode {",
        "  d_car : real [0, 120]",
        "  v_car : real [0, 20]",
        "  d_ped : real [-1, 20]",
        "  v_ped : real [-1, 3]",
        "  light : {unseen, red, yellow, green}",
        "}",
        "action throttle : {1.0, 0.5, 0.25, 0.0, -0.25, -0.5, -1.0}",
        "param target_speed : real [0, 15]",
        "let to_crossing = d_car - 40",
        "",
    ]
    for k in range(n_rules):
        kind = k % 4
        lo = rng.randrange(0, 19)
        if kind == 0:
            a, b = rng.randrange(5, 30) / 10, rng.randrange(-50, 50) / 10
            when = f"{lo} <= v_car < {lo + 1} and to_crossing >= {a} * v_car + {b}"
            allow = rng.choice(["throttle >= -0.25", "throttle <= 0", "throttle == -1.0", "*"])
        elif kind == 1:
            light = rng.choice(["red", "yellow", "green"])
            c = rng.randrange(0, 19)
            when = f"light == {light} and d_ped > {c} and to_crossing < {rng.randrange(0, 60)}"
            allow = f"throttle <= 0, target_speed <= v_car / 2 + {rng.randrange(1, 5)}"
        elif kind == 2:
            c, d = rng.randrange(0, 18), rng.randrange(0, 25) / 10
            when = f"{c} <= d_ped <= {c + 2} and (v_ped > {d} or light == yellow) and light != unseen"
            allow = "throttle in {0.0, -0.25, -0.5}"
        else:
            when = f"to_crossing > {rng.randrange(40, 80)} and v_car <= {lo / 4}"
            allow = f"throttle >= -0.5, target_speed <= {rng.randrange(2, 15)}"
        lines += [f"rule r{k}:", f"  when {when}", f"  allow {allow}", ""]
    lines += ["otherwise allow throttle <= 0.25", "fallback throttle = -1.0, target_speed = 0"]
    return "\n".join(lines) + "\n"


def slabs(n: int, seed: int = 0) -> str:
    """Nested half-spaces `1*x0 + 2*x1 + 3*x2 + 1*x3 + 2*x4 < c_i`, c_i rising (speed bands, and what
    rule families generate): every earlier rule's box meets every later one's. `seed` is unused."""
    lines = [f"ruleset slabs_{n}", "", "mode {", *(f"  x{k} : real [0, 10]" for k in range(5)), "}", "",
             "action a : {0, 1, 2}", ""]
    top = 90.0  # the largest value of 1*x0 + 2*x1 + 3*x2 + 1*x3 + 2*x4 on the box
    for i in range(n):
        c = (i + 1) * top / (n + 1)
        lines += [f"rule r{i}:", f"  when 1*x0 + 2*x1 + 3*x2 + 1*x3 + 2*x4 < {c:.6f}", f"  allow a <= {i % 3}", ""]
    lines += ["otherwise allow a == 0", "", "fallback a = 0", ""]
    return "\n".join(lines)


def family(n: int, seed: int = 0) -> str:
    """One `rule band[k in 0..n-1]` declaration, expanded by the front end to n speed bands with a
    stopping-distance comparison over two variables. `seed` is unused."""
    return "\n".join([
        f"ruleset family_{n}",
        "",
        "mode {",
        f"  v : real [0, {n}]",
        f"  room : real [0, {n * n // 8 + n}]",  # above every band's threshold: no band is vacuous
        "  light : {red, yellow, green}",
        "}",
        "",
        "action throttle : {-1.0, -0.5, 0.0, 0.5, 1.0}",
        "",
        f"rule band[k in 0..{n - 1}] \"one 1 m/s speed band: stoppable\":",
        "  when k <= v < k + 1 and room >= (0.25 + 0.125 * k) * v - 0.0625 * k * (k + 1) and light != red",
        "  allow throttle >= -0.5",
        "",
        "otherwise allow throttle == -1.0",
        "",
        "fallback throttle = -1.0",
        "",
        "require brake_on_red: light == red => throttle <= 0",
        "",
    ])


ENUMS = {"zone": 20, "lane": 8, "weather": 6, "kind": 10}


def enums(n: int, seed: int = 0) -> str:
    """Four enumerations (20, 8, 6 and 10 members) and one real in every guard."""
    rng = random.Random(seed)
    lines = [f"ruleset enums_{n}", "", "mode {"]
    lines += [f"  {e} : {{{', '.join(f'{e[0]}{m}' for m in range(size))}}}" for e, size in ENUMS.items()]
    lines += ["  speed : real [0, 40]", "}", "", "action throttle : {-1.0, 0.0, 1.0}",
              "action steer : {left, keep, right}", ""]
    for i in range(n):
        conj = []
        for e, size in ENUMS.items():
            r = rng.random()
            if r < 0.45:
                conj.append(f"{e} == {e[0]}{rng.randrange(size)}")
            elif r < 0.75:
                ms = rng.sample(range(size), rng.randint(2, 3))
                conj.append(f"{e} in {{{', '.join(f'{e[0]}{m}' for m in ms)}}}")
            elif r < 0.9:
                conj.append(f"{e} != {e[0]}{rng.randrange(size)}")
        a = rng.uniform(0, 35)
        conj.append(f"{a:.2f} <= speed < {a + rng.uniform(1, 5):.2f}")
        allow = rng.choice(["*", "throttle <= 0.0", "steer != left", "throttle in {-1.0, 0.0}, steer == keep"])
        lines += [f"rule r{i}:", f"  when {' and '.join(conj)}", f"  allow {allow}", ""]
    lines += ["otherwise allow throttle == -1.0", "", "fallback throttle = -1.0, steer = keep", ""]
    return "\n".join(lines)


def repeated(text: str, n: int) -> str:
    """`text` (a rule file ending in `otherwise`) with its rule declarations repeated until there are
    at least `n` rules: copy c renames `NAME` to `NAME_cC` (every later copy is shadowed by the first)."""
    from numerla_dsl.frontend import check

    head, _, rest = text.partition("\nrule ")
    body, _, tail = ("rule " + rest).rpartition("\notherwise ")
    ir, _ = check(text)
    per_copy = len(ir.rules) if ir is not None and ir.rules else 1
    copies = max(1, -(-n // per_copy))
    out = [head, ""]
    for c in range(copies):
        out.append(body if c == 0 else re.sub(r"^rule (\w+)", rf"rule \1_c{c}", body, flags=re.M))
    out.append("\notherwise " + tail)
    return "\n".join(out)


def banded(n_rules: int = 100) -> str:
    """A car on a line approaching a wall at x = 200: rule k covers the speed band [k/20, (k+1)/20)
    (up to 5 m/s) and allows anything while x + 12 v <= 150; elsewhere it brakes. Linear dynamics and
    the linear inductive invariant x + 12 v <= 162, v <= 5.2."""
    lines = ["ruleset bands_generated", "mode {", "  x : real [0, 200]", "  v : real [0, 20]", "}",
             "action a : {1, 0, -1}"]
    width = 5 / n_rules
    for k in range(n_rules):
        lo, hi = k * width, (k + 1) * width
        lines.append(f"rule band_{k}: when {lo:.4f} <= v < {hi:.4f} and x + 12 * v <= 150 allow *")
    lines += ["otherwise allow a == -1", "fallback a = -1",
              "dynamics {", "  dt = 0.1", "  vn = v + dt * a", "  vc = if vn < 0 then 0 else if vn > 20 then 20 else vn",
              "  v' = vc", "  x' = x + dt * vc", "}",
              "init x == 0 and v == 0", "hazard x >= 200",
              "invariant line: x + 12 * v <= 162 and v <= 5.2"]
    return "\n".join(lines) + "\n"
