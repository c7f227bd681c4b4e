"""Rule files of N rules in the shapes users write, for `numerla bench --only lint-cli` (issue 20).

Every generator is seeded and returns the text of one rule file with (about) `n` rules:

* `random`: the analysis bench's table of small cells (`runtime.applications.bench.analysis.generate`);
* `slabs`: nested half-spaces `1*x0 + 2*x1 + 3*x2 + 1*x3 + 2*x4 < c_i`, c_i rising (speed bands,
  and what rule families generate): every earlier rule's box meets every later one's;
* `family`: one `rule band[k in 0..n-1]` declaration, expanded by the front end to n speed bands
  with a stopping-distance comparison over two variables;
* `enums`: four enumerations (20, 8, 6 and 10 members) and one real in every guard;
* `crosswalk`: the rules of the shipped `rules/crosswalk.ssc` repeated (renamed) until there are at
  least n (every later copy is shadowed by the first: a file of mostly SSC102).
"""

from __future__ import annotations

import random
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def random_cells(n: int, seed: int = 0) -> str:
    from numerla_dsl.random_rules import generate

    return generate(n, seed)


def slabs(n: int, seed: int = 0) -> str:
    lines = [f"ruleset slabs_{n}", "", "mode {", *(f"  x{k} : real [0, 10]" for k in range(5)), "}", "",
             "action a : {0, 1, 2}", ""]
    top = 90.0  # the largest value of 1*x0 + 2*x1 + 3*x2 + 1*x3 + 2*x4 on the box
    for i in range(n):
        c = (i + 1) * top / (n + 1)
        lines += [f"rule r{i}:", f"  when 1*x0 + 2*x1 + 3*x2 + 1*x3 + 2*x4 < {c:.6f}", f"  allow a <= {i % 3}", ""]
    lines += ["otherwise allow a == 0", "", "fallback a = 0", ""]
    return "\n".join(lines)


def family(n: int, seed: int = 0) -> str:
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


def crosswalk(n: int, seed: int = 0) -> str:
    """`rules/crosswalk.ssc` with its rule declarations repeated: copy c renames `NAME` to `NAME_cC`."""
    from numerla_dsl.frontend import check

    text = (ROOT / "rules" / "crosswalk.ssc").read_text(encoding="utf-8")
    head, _, rest = text.partition("\nrule ")
    body, _, tail = ("rule " + rest).rpartition("\notherwise ")
    ir, _ = check(text, "crosswalk.ssc")
    per_copy = len(ir.rules) if ir is not None else 1
    copies = max(1, -(-n // per_copy))
    out = [head, ""]
    for c in range(copies):
        out.append(body if c == 0 else re.sub(r"^rule (\w+)", rf"rule \1_c{c}", body, flags=re.M))
    out.append("\notherwise " + tail)
    return "\n".join(out)


SHAPES = {"random": random_cells, "slabs": slabs, "family": family, "enums": enums, "crosswalk": crosswalk}

__all__ = ["SHAPES", "crosswalk", "enums", "family", "random_cells", "slabs"]
