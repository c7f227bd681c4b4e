"""No import cycles between the modules of `numerla_dsl` and `runtime`.

The graph is read from the source (the AST), not by importing: an edge A -> B for every
`import B` / `from B import x` in A, at module level or inside a function (a lazy import is still a
dependency), except under `if TYPE_CHECKING:` (annotations only; nothing runs). `from P import m`
where `m` is a submodule of the package P is an edge to `P.m`. A cycle fails the test with its
modules in order, so that the fix (move the shared piece down, or pass it in) is plain to see.
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("numerla_dsl", "runtime")


def _modules() -> dict[str, Path]:
    out: dict[str, Path] = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = f
    return out


def _typing_only(tree: ast.AST) -> set[int]:
    """ids of the nodes under `if TYPE_CHECKING:`."""
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If):
            test = node.test
            name = test.id if isinstance(test, ast.Name) else test.attr if isinstance(test, ast.Attribute) else None
            if name == "TYPE_CHECKING":
                skip.update(id(n) for sub in node.body for n in ast.walk(sub))
    return skip


def _imports(module: str, path: Path, modules: dict[str, Path]) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = _typing_only(tree)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    targets: list[str] = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            targets += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([base] if base else []))
            targets += [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
    out: set[str] = set()
    for t in targets:
        while t and t not in modules:  # `numerla_dsl.ir.Pred` -> the module numerla_dsl.ir
            t = t.rpartition(".")[0]
        if t and t != module:
            out.add(t)
    return out


def import_graph() -> nx.DiGraph:
    modules = _modules()
    g = nx.DiGraph()
    g.add_nodes_from(modules)
    for m, path in modules.items():
        g.add_edges_from((m, t) for t in _imports(m, path, modules))
    return g


def test_the_graph_sees_the_imports() -> None:
    # the reader must keep finding edges, lazy ones included (else "no cycle" would be vacuous)
    g = import_graph()
    assert g.has_edge("numerla_dsl.frontend", "numerla_dsl.parser")  # a lazy import in a function
    assert g.has_edge("runtime.embedding.replay", "runtime.embedding.monitor")
    assert g.has_edge("numerla_dsl.lint", "numerla_dsl.analysis")
    assert not g.has_edge("runtime.embedding.monitor", "numerla_dsl.compiled")  # TYPE_CHECKING only


def test_there_are_no_import_cycles() -> None:
    g = import_graph()
    cycles = [sorted(c) for c in nx.strongly_connected_components(g) if len(c) > 1]
    shown = "\n".join(" -> ".join(nx.find_cycle(g.subgraph(c))[i][0] for i in range(len(nx.find_cycle(g.subgraph(c)))))
                      for c in cycles)
    assert not cycles, f"import cycles:\n{shown}"


def test_cola_knows_no_scenario() -> None:
    # the belief gets its likelihood model as an argument (Belief.from_behaviours), and COLA's
    # training set-up, PPO over the tasks (`ppo`) and collecting D_z in them (`offline_data`), gets
    # the scenario's tasks as one (`tasks.TaskSet`, built by `runtime.scenarios.envs.EnvChoice.tasks`)
    g = import_graph()
    cola = [m for m in g if m.startswith("runtime.learning.cola.")]
    assert {"runtime.learning.cola.belief", "runtime.learning.cola.clo", "runtime.learning.cola.ppo",
            "runtime.learning.cola.offline_data"} <= set(cola)  # fmt: skip
    # no edge into a scenario, directly or through another module (lazy imports count)
    reach = {m: sorted(t for t in nx.descendants(g, m) if t.startswith("runtime.scenarios")) for m in cola}
    assert {m: t for m, t in reach.items() if t} == {}
