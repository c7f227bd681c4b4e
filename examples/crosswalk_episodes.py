"""Render one crosswalk episode per pedestrian mode: a PNG strip of frames and an animated GIF.

The car is driven by full throttle behind the shipped rule file (the shield replaces a disallowed
action by the allowed one nearest in value), so the strip shows the rules at work: slowing for a
waiting pedestrian, committing, or stopping for a walker.

    SDL_VIDEODRIVER=offscreen python examples/crosswalk_episodes.py [--gap 15] [--out out/crosswalk] [--env sumo]

Writes `<out>/<mode>_gap<gap>.png` (every `--every`-th frame, stacked) and `<out>/<mode>_gap<gap>.gif`.
"""

from __future__ import annotations

import argparse
import io
import os
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")  # headless; "dummy" would give black frames
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402  (pillow comes with matplotlib)

import numerla_dsl  # noqa: E402
from numerla_dsl.atomic_write import atomic_write_bytes  # noqa: E402
from runtime.scenarios.crosswalk.behaviours import BEHAVIOURS  # noqa: E402
from runtime.scenarios.crosswalk.env import ACTIONS  # noqa: E402
from runtime.scenarios.envs import ENVS, get_env  # noqa: E402

ACTION_VALUES = np.array(ACTIONS)
ROOT = Path(__file__).resolve().parents[1]


def shielded(mask: np.ndarray, proposed: int) -> int:
    if mask[proposed]:
        return proposed
    allowed = np.flatnonzero(mask)
    distance = np.abs(ACTION_VALUES[allowed] - ACTION_VALUES[proposed])
    best = allowed[distance == distance.min()]
    return int(best[np.argmin(ACTION_VALUES[best])])


def episode_frames(behaviour: str, gap: float, seed: int, ruleset, sim: str = "highway") -> tuple[list[np.ndarray], dict]:
    env = get_env(sim).make(gap, behaviour, render_mode="rgb_array")
    _, info = env.reset(seed=seed)
    frames = [env.render()]
    while True:
        action = shielded(ruleset.decide(info["mode"]).masks["throttle"], ACTIONS.index(1.0))
        _, _, terminated, truncated, info = env.step(action)
        frames.append(env.render())
        if terminated or truncated:
            break
    env.close()
    return frames, info


def first_yielding_seed(behaviour: str, gap: float, ruleset, tries: int = 200, sim: str = "highway") -> int:
    """The first seed whose episode has the pedestrian walk before the car passes (the car yields)."""
    env = get_env(sim).make(gap, behaviour)
    for seed in range(tries):
        _, info = env.reset(seed=seed)
        while True:
            action = shielded(ruleset.decide(info["mode"]).masks["throttle"], ACTIONS.index(1.0))
            _, _, terminated, truncated, info = env.step(action)
            if info["pedestrian_started"] and info["to_crossing"] > 0:
                env.close()  # (SUMO: the process's one libsumo simulation is needed next)
                return seed
            if terminated or truncated or info["to_crossing"] <= 0:
                break
    env.close()
    return 0


def _png_bytes(image: Image.Image, **kwargs) -> bytes:
    buffer = io.BytesIO()
    image.save(buffer, **kwargs)
    return buffer.getvalue()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gap", type=float, default=15.0)
    parser.add_argument("--seed", type=int, default=None, help="default: the first seed where the car must yield")
    parser.add_argument("--every", type=int, default=6, help="every n-th frame goes into the strip")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "crosswalk")
    parser.add_argument("--rules", type=Path, default=ROOT / "rules" / "crosswalk.ssc")
    parser.add_argument("--modes", nargs="*", default=["well_behaved", "jaywalking"], choices=list(BEHAVIOURS))
    parser.add_argument("--env", default="highway", choices=list(ENVS), help="simulator (sumo: numerla[sumo])")
    args = parser.parse_args(argv)
    ruleset = numerla_dsl.load(args.rules)
    for mode in args.modes:
        seed = args.seed if args.seed is not None else first_yielding_seed(mode, args.gap, ruleset, sim=args.env)
        frames, info = episode_frames(mode, args.gap, seed, ruleset, sim=args.env)
        picked = frames[:: args.every] + ([frames[-1]] if (len(frames) - 1) % args.every else [])
        strip = Image.fromarray(np.concatenate(picked, axis=0))
        stem = args.out / f"{'' if args.env == 'highway' else args.env + '_'}{mode}_gap{args.gap:g}"
        atomic_write_bytes(stem.with_suffix(".png"), _png_bytes(strip, format="PNG"))
        gif = [Image.fromarray(f) for f in frames]
        atomic_write_bytes(
            stem.with_suffix(".gif"),
            _png_bytes(gif[0], format="GIF", save_all=True, append_images=gif[1:], duration=100, loop=0),
        )
        outcome = "collision" if info["collision"] else ("arrived" if info["arrived"] else "time limit")
        print(f"{mode} (seed {seed}): {len(frames) - 1} steps, {outcome} -> {stem}.png, {stem}.gif")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
