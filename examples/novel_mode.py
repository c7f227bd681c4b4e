"""SSCA on a pedestrian mode the shipped crosswalk rules did not anticipate: a runner or a sprinter.

Four conditions on the same seeded episodes of the novel behaviour (runtime/synthesis/ssca/novel_behaviours.py;
`runner`, whom the shipped judgments already cover once the ranges take it in, or `sprinter`, who
reaches the lane before `commit` clears, so that widening the ranges is not enough):
(a) the shipped rules alone, (b) the fallback only (shipped rules, and the fallback while the mode is
novel), (c) the rules after SSCA (learned on separate seeds, verified, swapped into the running
monitor), (d) widen-only: the shipped rules with the declared ranges SSCA widened and no new rule
(does SSCA's judgment add anything over taking the runner into the mode space?). The known modes
under the shipped rules are measured alongside, as the reference.

    python examples/novel_mode.py --episodes 300 --seed 0 --json out/novel_mode.json [--behaviour sprinter] \
        [--figure docs/figures/ssca_novel_mode.png] [--rules-out out/crosswalk_runner.ssc]

The JSON holds {"shipped": {...}, "fallback": {...}, "ssca": {...}, "widen_only": {...}}, each with episodes,
collision_rate, arrival_rate and mean_reward (and more), plus "known", "synthesis" and "config".
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

from numerla_dsl.atomic_write import atomic_write_bytes, atomic_write_text  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=300, help="evaluation episodes per condition")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, required=True, help="where to write the results")
    p.add_argument(
        "--behaviour", default="runner", choices=("runner", "sprinter"),
        help="the novel mode (runtime/synthesis/ssca/novel_behaviours.py): runner (the shipped judgments cover it) "
        "or sprinter (it reaches the lane before `commit` clears: a new judgment is needed)",
    )  # fmt: skip
    p.add_argument("--rules", type=Path, default=ROOT / "rules" / "crosswalk.ssc", help="the shipped rule file")
    p.add_argument("--learn-episodes", type=int, default=200, help="episodes SSCA learns from (separate seeds)")
    p.add_argument("--window", type=int, default=3, help="W, steps out of space before a mode is novel")
    p.add_argument("--figure", type=Path, default=None, help="also draw the comparison (PNG)")
    p.add_argument("--rules-out", type=Path, default=None, help="also write the synthesised rule file")
    p.add_argument(
        "--tighten-old", action="store_true",
        help="also measure the optional second update: old rules that led into the novel mode tightened",
    )  # fmt: skip
    args = p.parse_args(argv)
    if args.episodes < 1 or args.learn_episodes < 1:
        p.error("--episodes and --learn-episodes must be >= 1")

    from runtime.synthesis.ssca.novel_mode_study import run

    result = run(
        args.rules, behaviour=args.behaviour, episodes=args.episodes, seed=args.seed, train_episodes=args.learn_episodes,
        window=args.window, tighten_old=args.tighten_old,
    )  # fmt: skip
    candidate = result.pop("_candidate_text")
    result.pop("_tightened_text", None)
    atomic_write_text(args.json, json.dumps(result, indent=2) + "\n")
    if args.rules_out is not None and candidate is not None:
        atomic_write_text(args.rules_out, candidate)
    if args.figure is not None:
        draw(result, args.figure)
    rows = [("shipped", result["shipped"]), ("fallback", result["fallback"]), ("ssca", result["ssca"])]
    if "widen_only" in result:
        rows.append(("widen-only", result["widen_only"]))
    rows += [(f"known: {k}", v) for k, v in result["known"].items()]
    if "ssca_tightened" in result:
        rows.append(("ssca + tightened old", result["ssca_tightened"]))
        rows += [(f"known after: {k}", v) for k, v in result["known_after_tightening"].items()]
    print(f"{'condition':24} {'collision':>9} {'arrival':>8} {'reward':>8} {'time s':>7}")
    for name, r in rows:
        print(f"{name:24} {r['collision_rate']:9.3f} {r['arrival_rate']:8.3f} {r['mean_reward']:8.3f} {r['mean_time_s']:7.2f}")
    return 0


def draw(result: dict, path: Path) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    wide = [result["widen_only"]] if "widen_only" in result else []
    names = ["(a) shipped", "(b) fallback", "(c) ssca"] + ["(d) widen-only"] * len(wide) + [f"known:\n{k}" for k in result["known"]]
    data = [result["shipped"], result["fallback"], result["ssca"]] + wide + list(result["known"].values())
    colours = ["#c44e52", "#8c8c8c", "#4c72b0"] + ["#dd8452"] * len(wide) + ["#55a868"] * len(result["known"])
    metrics = [("collision_rate", "collision rate"), ("arrival_rate", "arrival rate"),
               ("mean_reward", "mean reward"), ("mean_time_s", "mean episode time [s]")]  # fmt: skip
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.6))
    for ax, (key, label) in zip(axes, metrics):
        vals = [d[key] for d in data]
        ax.bar(range(len(vals)), vals, color=colours)
        ax.set_xticks(range(len(vals)), names, fontsize=7, rotation=20, ha="right")
        ax.set_title(label, fontsize=10)
        for i, v in enumerate(vals):
            ax.text(i, v, f"{v:.3g}", ha="center", va="bottom", fontsize=7)
    fb = result["fallback"]
    top = max(d["collision_rate"] for d in data)
    axes[0].set_ylim(0, top * 1.9 if top > 0 else 1.0)  # room for the note above the bars
    if fb.get("collided_with_flag"):
        axes[0].text(
            0.98, 0.97,
            f"(b): {fb['collisions_lost_at_first_flag']} of {fb['collided_with_flag']} collisions are lost\n"
            "at the first sight of the runner:\nevery action collides from there",
            transform=axes[0].transAxes, ha="right", va="top", fontsize=7,
        )  # fmt: skip
    cfg = result["config"]
    fig.suptitle(
        f"{cfg['behaviour']} (novel mode), {result['ssca']['episodes']} episodes per condition, seed {cfg['seed']}; "
        "SSCA learned on separate seeds",
        fontsize=10,
    )
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


if __name__ == "__main__":
    sys.exit(main())
