"""The SSCA experiment on the crosswalk: a novel pedestrian mode, three ways to meet it.

* ``shipped``: the shipped rules alone. The monitor applies the fallback on each out-of-space
  step (the language's rule 1) and the rules everywhere else.
* ``fallback``: the shipped rules with novelty detection and no synthesis: once the mode is novel
  (out-of-space for W steps), the car drives under the fallback until W clean steps have passed.
* ``ssca``: as ``fallback`` during a separate learning phase (its own seeds), whose samples SSCA
  turns into a verified rule that is swapped into the *same running monitor*; then the
  evaluation episodes.

The task policy behind the monitor is the speed-seeking one: the highest throttle the allowed set
contains (a stress test of the rules, and the policy whose arrival rate the rules must keep up).
Every condition runs on the same evaluation seeds, and episode i uses gap `GAPS[i % 3]`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from runtime.crosswalk.env import ACTIONS, GAPS
from runtime.ssca.crosswalk import ActionMap, fastest_allowed, rollout_spec, snapshot
from runtime.ssca.detection import NoveltyDetector
from runtime.ssca.pipeline import SSCAConfig, SynthesisReport, synthesize

TRAIN_SEED_OFFSET = 1_000_000  # learning-phase seeds never coincide with evaluation seeds


@dataclass
class ConditionResult:
    episodes: int
    collision_rate: float
    arrival_rate: float
    mean_reward: float
    mean_time_s: float  # mean episode length
    fallback_share: float  # share of steps driven under the fallback
    collisions: int
    arrivals: int
    collided: list[int] = field(default_factory=list, repr=False)  # episode positions

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("collided")
        return d


def make_env(behaviour: str, gap: float) -> Any:
    import gymnasium as gym

    from runtime.crosswalk.registration import register_envs
    from runtime.ssca.novel_behaviours import register_novel_behaviours

    register_envs()
    register_novel_behaviours()
    return gym.make("numerla/Crosswalk-v0", config={"behaviour": behaviour, "gap": gap}).unwrapped


def drive(
    monitor: Any,
    behaviour: str,
    seeds: Sequence[int],
    *,
    detector: NoveltyDetector | None = None,
    keep_snapshots: bool = False,
    gaps: Sequence[float] | None = None,
) -> ConditionResult:
    """Run one episode per seed behind `monitor`; with a `detector`, drive under the fallback while
    the mode is novel (and, with `keep_snapshots`, keep a simulator copy of every flagged step).
    Episode i uses `gaps[i]`, by default `GAPS[i % 3]`."""
    envs = {g: make_env(behaviour, g) for g in GAPS}
    amap = ActionMap(monitor.ruleset)  # a swap keeps the controls (Monitor.swap checks), so it stays valid
    collisions = arrivals = 0
    rewards: list[float] = []
    steps_total = fallback_steps = 0
    times: list[float] = []
    collided: list[int] = []
    for i, seed in enumerate(seeds):
        env = envs[gaps[i] if gaps is not None else GAPS[i % len(GAPS)]]
        _, info = env.reset(seed=int(seed))
        total, done = 0.0, False
        while not done:
            mode = info["mode"]
            decision = monitor.decide(mode)
            novel = False
            if detector is not None:
                novel = detector.observe(
                    mode,
                    out_of_space=decision.out_of_space,
                    snapshot=(lambda e=env: snapshot(e)) if keep_snapshots else None,
                    reason=decision.reason,
                )
            if novel:
                action = amap.fallback_env
            else:
                action = fastest_allowed(amap.env_mask(decision))
            fallback_steps += int(novel or decision.source == "fallback")
            _, r, terminated, truncated, info = env.step(action)
            total += float(r)
            steps_total += 1
            done = terminated or truncated
        if detector is not None:
            detector.end_episode()
        collisions += int(info["collision"])
        if info["collision"]:
            collided.append(i)
        arrivals += int(info["arrived"])
        rewards.append(total)
        times.append(float(info["time"]))
    n = len(seeds)
    return ConditionResult(
        episodes=n,
        collision_rate=collisions / n if n else 0.0,
        arrival_rate=arrivals / n if n else 0.0,
        mean_reward=float(np.mean(rewards)) if rewards else 0.0,
        mean_time_s=float(np.mean(times)) if times else 0.0,
        fallback_share=fallback_steps / steps_total if steps_total else 0.0,
        collisions=collisions,
        arrivals=arrivals,
        collided=collided,
    )


def inevitable_collisions(
    ruleset: Any, detector: NoveltyDetector, collided: Sequence[int], *, horizon: int = 30, seed: int = 0
) -> tuple[int, int]:
    """Of the collided episodes, how many were already lost when the mode was first flagged: from
    the first flagged state, every action held while the mode stays out of the old space collides
    within `horizon` steps. Returns (lost at the first flag, collided episodes with a flag)."""
    from runtime.ssca.allowed_set import Snapshot, rollout_collides

    first: dict[int, Any] = {}
    for s in detector.samples:
        first.setdefault(s.episode, s)
    spec = rollout_spec(ruleset, lambda m: bool(ruleset.decide(m).out_of_space))
    rng = np.random.default_rng(seed)
    lost = seen = 0
    for ep in collided:
        s = first.get(ep)
        if s is None or s.snapshot is None:
            continue
        seen += 1
        snap = Snapshot(s.snapshot, s.mode)
        if all(rollout_collides(snap, [a], spec, horizon, True, rng) for a in range(len(ACTIONS))):
            lost += 1
    return lost, seen


def learn(
    monitor: Any,
    rules_text: str,
    rules_path: str | None,
    behaviour: str,
    episodes: int,
    seed: int,
    *,
    window: int = 3,
    config: SSCAConfig | None = None,
) -> tuple[SynthesisReport, NoveltyDetector, ConditionResult]:
    """The learning phase: drive `episodes` under the fallback-on-novelty agent, keep the samples,
    synthesise and verify a rule. The caller adopts it (`runtime.ssca.adopt.adopt`)."""
    detector = NoveltyDetector(window=window, seed=seed)
    seeds = [TRAIN_SEED_OFFSET + seed * 10_000 + i for i in range(episodes)]
    phase = drive(monitor, behaviour, seeds, detector=detector, keep_snapshots=True)
    cfg = config or SSCAConfig(seed=seed)
    base = monitor.ruleset
    report = synthesize(
        rules_text,
        rules_path,
        detector.samples,
        detector.known,
        lambda in_cell: rollout_spec(base, in_cell),
        [ACTIONS[i] for i in range(len(ACTIONS))],
        cfg,
    )
    return report, detector, phase


def run(
    rules_path: str | Path,
    *,
    behaviour: str = "runner",
    episodes: int = 300,
    seed: int = 0,
    train_episodes: int = 60,
    window: int = 3,
    config: SSCAConfig | None = None,
    known_behaviours: Sequence[str] = ("well_behaved", "jaywalking"),
) -> dict[str, Any]:
    """The three conditions on the novel behaviour, and the shipped rules on the known modes."""
    import numerla_dsl
    from runtime.monitor import Monitor
    from runtime.ssca.adopt import adopt

    path = str(rules_path)
    text = Path(path).read_text(encoding="utf-8")
    seeds = [seed * 10_000 + i for i in range(episodes)]
    shipped = numerla_dsl.parse(text, path)

    out: dict[str, Any] = {}
    out["shipped"] = drive(Monitor(shipped), behaviour, seeds).to_dict()
    fb_detector = NoveltyDetector(window=1, seed=seed)  # window 1: the very first flagged state
    fb = drive(Monitor(shipped), behaviour, seeds, detector=NoveltyDetector(window=window))
    out["fallback"] = fb.to_dict()
    # replay the collided episodes, keeping the first flagged state of each (the trajectory up to
    # it is the same: out-of-space steps get the fallback with any window)
    drive(
        Monitor(shipped), behaviour, [seeds[i] for i in fb.collided], detector=fb_detector,
        keep_snapshots=True, gaps=[GAPS[i % len(GAPS)] for i in fb.collided],
    )  # fmt: skip
    lost, flagged = inevitable_collisions(shipped, fb_detector, list(range(len(fb.collided))), seed=seed)

    monitor = Monitor(shipped)  # the running monitor that SSCA updates in place
    report, detector, phase = learn(
        monitor, text, path, behaviour, train_episodes, seed, window=window, config=config
    )
    adopted = adopt(monitor, report.verification) if report.verification is not None else False
    out["ssca"] = drive(monitor, behaviour, seeds, detector=NoveltyDetector(window=window)).to_dict()
    out["known"] = {
        b: drive(Monitor(shipped), b, seeds, detector=NoveltyDetector(window=window)).to_dict()
        for b in known_behaviours
    }
    out["synthesis"] = {
        **report.summary(),
        "placement": report.candidate.placement if report.candidate else None,
        "adopted": adopted,
        "learning_episodes": train_episodes,
        "learning_phase": phase.to_dict(),
        "detections": detector.detections,
    }
    out["fallback"]["collisions_lost_at_first_flag"] = lost
    out["fallback"]["collided_with_flag"] = flagged
    out["config"] = {
        "behaviour": behaviour,
        "seed": seed,
        "window": window,
        "policy": "speed-seeking (highest allowed throttle)",
        "gaps": list(GAPS),
        "rules": path,
    }
    out["_candidate_text"] = report.candidate.text if report.candidate else None
    return out
