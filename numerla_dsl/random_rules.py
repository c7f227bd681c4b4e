"""Seeded random rule files, for the tests and the benchmarks alike (one generator, one place).

Each function gives the text of a valid rule file over the crosswalk's mode space, the same text
for the same arguments on every machine (`random.Random(seed)`):

* `generate(n_rules, seed)`: a table of small cells, like a large hand-written or SSCA-synthesised
  file, with a few deliberate problems (shadowed, vacuous, partly empty sets) for the analyses;
* `poly_generate(n_rules, seed)`: the same with polynomial guards (grammar version 2);
* `crosswalk_like(n_rules, seed)`: speed bands and light conditions with moving bounds, the
  workload of the compiled function's benchmark.

The property-based tests draw their files from hypothesis strategies instead (tests/strategies.py),
which shrink a failure to a small example; these are for sizes hypothesis does not reach.
"""

from __future__ import annotations

import random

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
