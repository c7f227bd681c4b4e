"""Draws docs/figures/architecture.png: the pipeline of the language and the packages of the runtime.

    python docs/figures/architecture.py      # rewrites docs/figures/architecture.png

The boxes are the packages as they are (PACKAGES below names the folder of each); edit the table
when a package moves, and run this again. Drawn with matplotlib (already a dependency of the
experiment extra) rather than graphviz, which is not installed everywhere.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyBboxPatch  # noqa: E402

OUT = Path(__file__).with_name("architecture.png")

# The language's pipeline, left to right: (label, folder or module).
PIPELINE = [
    ("rule file", "*.ssc"),
    ("lexer + parser", "lexer.py, parser.py\n-> CST (cst.py)"),
    ("front end", "lower/ (SSC001-009)"),
    ("IR", "ir.py"),
]
# What the IR feeds, top to bottom (the compiled function last: closest to the runtime).
CONSUMERS = [
    ("code generation", "target/ (C, ONNX)"),
    ("safety proof", "verify/ (SSC020-024, 109-117)"),
    ("reference interpreter", "interpreter.py (the exact oracle)"),
    ("analyses", "analysis/ (Z3, SSC101-110), run by lint.py"),
    ("compiled function", "compiled/: Ruleset.decide, decide_batch"),
]
# The runtime's packages: (name, folders, what it holds).
PACKAGES = [
    ("embedding", "embedding/: monitor/, shield, audit,\nreplay, highway_features", "what an agent embeds"),
    ("scenarios", "scenarios/: crosswalk/,\nsumo_crosswalk/, envs", "environments, their modes"),
    ("learning", "learning/: cola/, agent", "meta-policy, belief, CLO"),
    ("synthesis", "synthesis/: ssca/", "novel mode -> verified new rule"),
    ("applications", "applications/: cli/, experiment/,\nbench/, conform, mutation", "commands, experiments,\nbenches"),
]
# Who uses whom among the runtime packages (arrow from user to used).
USES = [("scenarios", "embedding"), ("learning", "embedding"), ("learning", "scenarios"),
        ("synthesis", "embedding"), ("synthesis", "scenarios"), ("applications", "learning"),
        ("applications", "synthesis")]

LANG, RUN, TEXT = "#dbe9f6", "#fde7c8", "#1f2d3d"


def _box(ax, x, y, w, h, title, sub, color):  # noqa: ANN001
    ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.02,rounding_size=0.08",
                                fc=color, ec="#5a6b7d", lw=1.2))
    ax.text(x + w / 2, y + h * 0.64, title, ha="center", va="center", fontsize=10.5, weight="bold", color=TEXT)
    ax.text(x + w / 2, y + h * 0.3, sub, ha="center", va="center", fontsize=7.6, color=TEXT, linespacing=1.15)


def _arrow(ax, a, b, **kw):  # noqa: ANN001
    ax.annotate("", xy=b, xytext=a, arrowprops=dict(arrowstyle="-|>", color="#5a6b7d", lw=1.1, **kw))


def draw() -> None:
    fig, ax = plt.subplots(figsize=(14, 9.4))
    ax.set_xlim(0, 14.2)
    ax.set_ylim(-0.7, 9.1)
    ax.axis("off")
    ax.text(0.2, 8.75, "numerla_dsl/: the language (it never imports runtime/)", fontsize=12, weight="bold", color=TEXT)
    w, h = 2.0, 0.9
    for i, (title, sub) in enumerate(PIPELINE):
        x = 0.2 + i * 2.3
        _box(ax, x, 6.6, w, h, title, sub, LANG)
        if i:
            _arrow(ax, (x - 0.3, 7.05), (x, 7.05))
    ir_right = 0.2 + 3 * 2.3 + w
    ys = {}
    for j, (title, sub) in enumerate(CONSUMERS):
        y = 8.2 - j * 0.9
        ys[title] = y
        _box(ax, 9.6, y - 0.36, 4.2, 0.72, title, sub, LANG)
        _arrow(ax, (ir_right, 7.05), (9.6, y))
    ax.text(13.8, 3.5, "runtime/: the packages of what runs", fontsize=12, weight="bold", color=TEXT, ha="right")
    pos, order = {}, {}
    xs = [0.2, 3.0, 5.8, 8.6, 11.4]
    for k, ((name, folders, holds), x) in enumerate(zip(PACKAGES, xs)):
        _box(ax, x, 1.4, 2.6, 1.8, name, f"{folders}\n\n{holds}", RUN)
        pos[name], order[name] = x + 1.3, k
    for a, b in USES:  # under the boxes, so that no arc crosses a label
        bend = -(0.22 + 0.05 * abs(order[a] - order[b]))
        _arrow(ax, (pos[a] - 0.15, 1.4), (pos[b] + 0.15, 1.4), connectionstyle=f"arc3,rad={bend}")
    # the runtime's doors into the language: the compiled function, and lint for SSCA's candidate
    _arrow(ax, (9.6, ys["compiled function"]), (pos["embedding"], 3.2))
    ax.text(4.6, 4.35, "the Monitor decides with a Ruleset", fontsize=8.5, color=TEXT, style="italic", rotation=9.5)
    _arrow(ax, (9.6, ys["analyses"]), (9.0, 3.2), connectionstyle="arc3,rad=0.25")
    ax.text(8.9, 4.55, "lint verifies\nSSCA's candidate", fontsize=8.5, color=TEXT, style="italic", ha="right")
    ax.text(0.2, -0.55, "Arrows: uses (imports). tests/test_import_graph.py keeps the module graph free of cycles;"
            " tests/test_docs_names.py keeps every name the docs use importable.", fontsize=8.5, color=TEXT)
    fig.savefig(OUT, dpi=110, bbox_inches="tight")
    plt.close(fig)


if __name__ == "__main__":
    draw()
    print(OUT)
