"""Rule files of N rules in the shapes users write, for `numerla bench --only lint-cli` (issue 20).

Every generator is seeded and returns the text of one rule file with (about) `n` rules; all but
`crosswalk` (which reads the shipped file) are `numerla_dsl.random_rules`'s:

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

from pathlib import Path

from numerla_dsl.random_rules import enums, family, generate, repeated, slabs

ROOT = Path(__file__).resolve().parents[3]


def random_cells(n: int, seed: int = 0) -> str:
    return generate(n, seed)


def crosswalk(n: int, seed: int = 0) -> str:
    """`rules/crosswalk.ssc` with its rule declarations repeated: copy c renames `NAME` to `NAME_cC`."""
    return repeated((ROOT / "rules" / "crosswalk.ssc").read_text(encoding="utf-8"), n)


SHAPES = {"random": random_cells, "slabs": slabs, "family": family, "enums": enums, "crosswalk": crosswalk}

__all__ = ["SHAPES", "crosswalk", "random_cells"]
