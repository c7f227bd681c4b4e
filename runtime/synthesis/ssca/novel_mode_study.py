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

from runtime.scenarios.crosswalk.env import ACTIONS, GAPS
from runtime.scenarios.crosswalk.synthesis import ActionMap, fastest_allowed, rollout_spec, snapshot
from runtime.synthesis.ssca.detection import NoveltyDetector
from runtime.synthesis.ssca.pipeline import SSCAConfig, SynthesisReport, synthesize

TRAIN_SEED_OFFSET = 1_000_000  # learning-phase seeds never coincide with evaluation seeds
KNOWN_BEHAVIOURS: tuple[str, ...] = ("well_behaved", "jaywalking")  # the modes the belief knows
PRECURSOR_WINDOW = 20  # steps (2 s) kept from before a novel mode shows, for `tighten_old`
SURPRISE_THRESHOLD = 5.0
"""-log of the best known mode's likelihood above which a step is flagged: 5 means every known mode
gives the transition a probability below 0.7%. A known pedestrian never scores above
-log(0.03) = 3.5 (a jaywalker's start), a running runner (4 m/s) scores the cap, -log(1e-9) = 20.7."""


def known_belief(modes: Sequence[str] = KNOWN_BEHAVIOURS) -> Any:
    """The belief over the known modes only (the novel mode is, by definition, not among them)."""
    from runtime.learning.cola.belief import Belief
    from runtime.scenarios.crosswalk.behaviours import get_behaviour

    return Belief.from_behaviours({m: get_behaviour(m) for m in modes})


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

    from runtime.scenarios.crosswalk.registration import register_envs
    from runtime.synthesis.ssca.novel_behaviours import register_novel_behaviours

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
    belief: Any = None,
    explained_rules: frozenset[str] = frozenset(),
) -> ConditionResult:
    """Run one episode per seed behind `monitor`; with a `detector`, drive under the fallback while
    the mode is novel (and, with `keep_snapshots`, keep a simulator copy of every flagged step).
    Episode i uses `gaps[i]`, by default `GAPS[i % 3]`. With a `belief` (over the known modes,
    `runtime.learning.cola.belief.Belief`) its surprise score feeds the detector too; a step decided by one
    of `explained_rules` (rules SSCA adopted) is not flagged by surprise."""
    envs = {g: make_env(behaviour, g) for g in GAPS}
    amap = ActionMap(monitor.ruleset)  # a swap keeps the controls (Monitor.swap checks), so it stays valid
    collisions = arrivals = 0
    rewards: list[float] = []
    steps_total = fallback_steps = 0
    times: list[float] = []
    collided: list[int] = []
    for i, seed in enumerate(seeds):
        env = envs[gaps[i] if gaps is not None else GAPS[i % len(GAPS)]]
        obs, info = env.reset(seed=int(seed))
        if belief is not None:
            belief.reset()
        total, done = 0.0, False
        while not done:
            mode = info["mode"]
            decision = monitor.decide(mode)
            novel = False
            if detector is not None:
                surprise = None
                if belief is not None:
                    belief.update(obs)
                    surprise = belief.surprise
                novel = detector.observe(
                    mode,
                    out_of_space=decision.out_of_space,
                    surprise=surprise,
                    explained=decision.rule in explained_rules,
                    snapshot=(lambda e=env: snapshot(e)) if keep_snapshots else None,  # copied when kept
                    reason=decision.reason,
                )
            if novel:
                action = amap.fallback_env
            else:
                action = fastest_allowed(amap.env_mask(decision))
            fallback_steps += int(novel or decision.source == "fallback")
            obs, r, terminated, truncated, info = env.step(action)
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
    from runtime.synthesis.ssca.allowed_set import Snapshot, rollout_collides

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
    surprise_threshold: float | None = SURPRISE_THRESHOLD,
    known_behaviours: Sequence[str] = KNOWN_BEHAVIOURS,
) -> tuple[SynthesisReport, NoveltyDetector, ConditionResult]:
    """The learning phase: drive `episodes` under the fallback-on-novelty agent, keep the samples,
    synthesise and verify a rule. The caller adopts it (`runtime.synthesis.ssca.adopt.adopt`)."""
    cfg = config or SSCAConfig(seed=seed)
    detector = NoveltyDetector(
        window=window, surprise_threshold=surprise_threshold, seed=seed,
        precursor_window=PRECURSOR_WINDOW if cfg.tighten_old else 0,
    )  # fmt: skip
    seeds = [TRAIN_SEED_OFFSET + seed * 10_000 + i for i in range(episodes)]
    phase = drive(
        monitor, behaviour, seeds, detector=detector, keep_snapshots=True,
        belief=known_belief(known_behaviours) if surprise_threshold is not None else None,
    )  # fmt: skip
    base = monitor.ruleset
    amap = ActionMap(base)
    report = synthesize(
        rules_text,
        rules_path,
        detector.samples,
        detector.known,
        lambda in_cell: rollout_spec(base, in_cell),
        [ACTIONS[i] for i in range(len(ACTIONS))],
        cfg,
        precursors=detector.precursors,
        rollout_factory=rollout_spec,
        env_mask=amap.env_mask,
    )
    return report, detector, phase


def run(
    rules_path: str | Path,
    *,
    behaviour: str = "runner",
    episodes: int = 300,
    seed: int = 0,
    train_episodes: int = 200,
    window: int = 3,
    config: SSCAConfig | None = None,
    known_behaviours: Sequence[str] = KNOWN_BEHAVIOURS,
    surprise_threshold: float | None = SURPRISE_THRESHOLD,
    tighten_old: bool = False,
) -> dict[str, Any]:
    """The conditions on the novel behaviour (shipped, fallback, SSCA, and the widen-only ablation:
    the shipped rules with SSCA's widened ranges and no new rule), and the shipped rules on the
    known modes."""
    import numerla_dsl
    from runtime.embedding.monitor import Monitor
    from runtime.synthesis.ssca.adopt import adopt

    path = str(rules_path)
    text = Path(path).read_text(encoding="utf-8")
    seeds = [seed * 10_000 + i for i in range(episodes)]
    shipped = numerla_dsl.parse(text, path)

    out: dict[str, Any] = {}
    out["shipped"] = drive(Monitor(shipped), behaviour, seeds).to_dict()
    fb_detector = NoveltyDetector(window=1, seed=seed)  # window 1: the very first flagged state
    def detector() -> NoveltyDetector:
        return NoveltyDetector(window=window, surprise_threshold=surprise_threshold, seed=seed)

    def belief() -> Any:
        return known_belief(known_behaviours) if surprise_threshold is not None else None

    fb_det = detector()
    fb = drive(Monitor(shipped), behaviour, seeds, detector=fb_det, belief=belief())
    out["fallback"] = fb.to_dict()
    # replay the collided episodes, keeping the first flagged state of each (the trajectory up to
    # it is the same: out-of-space steps get the fallback with any window)
    drive(
        Monitor(shipped), behaviour, [seeds[i] for i in fb.collided], detector=fb_detector,
        keep_snapshots=True, gaps=[GAPS[i % len(GAPS)] for i in fb.collided],
    )  # fmt: skip
    lost, flagged = inevitable_collisions(shipped, fb_detector, list(range(len(fb.collided))), seed=seed)

    def update(cfg: SSCAConfig | None) -> tuple[Any, Any, NoveltyDetector, Any, bool, frozenset[str]]:
        """A monitor on the shipped rules that SSCA learns on and updates in place: (monitor,
        report, learning detector, learning phase, adopted, the names of the rules it added)."""
        mon = Monitor(shipped)
        rep, learned, phase = learn(
            mon, text, path, behaviour, train_episodes, seed, window=window, config=cfg,
            surprise_threshold=surprise_threshold, known_behaviours=known_behaviours,
        )  # fmt: skip
        ok = adopt(mon, rep.verification) if rep.verification is not None else False
        names = frozenset(r.name for r in rep.candidate.rules) if ok and rep.candidate else frozenset()
        return mon, rep, learned, phase, ok, names

    monitor, report, learned, phase, adopted, new_rules = update(config)
    c_det = detector()
    out["ssca"] = drive(monitor, behaviour, seeds, detector=c_det, belief=belief(), explained_rules=new_rules).to_dict()
    out["ssca"]["detections"] = c_det.detections
    out["fallback"]["detections"] = fb_det.detections
    if report.widenings:  # the ablation: the shipped rules with only the declared ranges widened
        from runtime.synthesis.ssca.adopt import render_candidate

        wide = numerla_dsl.parse(render_candidate(text, report.base_ir, report.widenings, [], 0), path)
        w_det = detector()
        out["widen_only"] = drive(Monitor(wide), behaviour, seeds, detector=w_det, belief=belief()).to_dict()
        out["widen_only"]["detections"] = w_det.detections
        out["widen_only"]["widened"] = {w.var: [float(w.new[0]), float(w.new[1])] for w in report.widenings}
    out["known"] = {}
    for b in known_behaviours:
        k_det = detector()
        out["known"][b] = drive(Monitor(shipped), b, seeds, detector=k_det, belief=belief()).to_dict()
        out["known"][b]["detections"] = k_det.detections
    out["synthesis"] = {
        **report.summary(),
        "placement": report.candidate.placement if report.candidate else None,
        "adopted": adopted,
        "learning_episodes": train_episodes,
        "learning_phase": phase.to_dict(),
        "detections": learned.detections,
        "flagged_steps_out_of_space": learned.flagged_out_of_space,
        "flagged_steps_by_surprise": learned.flagged_by_surprise,
    }
    out["fallback"]["collisions_lost_at_first_flag"] = lost
    out["fallback"]["collided_with_flag"] = flagged
    if tighten_old:  # the optional second update, measured with what it costs the known modes
        import dataclasses

        m_t, rep_t, _, _, ok_t, names_t = update(dataclasses.replace(config or SSCAConfig(seed=seed), tighten_old=True))
        out["ssca_tightened"] = drive(
            m_t, behaviour, seeds, detector=detector(), belief=belief(), explained_rules=names_t
        ).to_dict()
        out["known_after_tightening"] = {
            b: drive(m_t, b, seeds, detector=detector(), belief=belief(), explained_rules=names_t).to_dict()
            for b in known_behaviours
        }
        out["synthesis_tightened"] = {**rep_t.summary(), "adopted": ok_t}
        out["_tightened_text"] = rep_t.candidate.text if rep_t.candidate else None
    out["config"] = {
        "behaviour": behaviour,
        "seed": seed,
        "window": window,
        "surprise_threshold": surprise_threshold,
        "belief_modes": list(known_behaviours),
        "policy": "speed-seeking (highest allowed throttle)",
        "gaps": list(GAPS),
        "rules": path,
    }
    out["_candidate_text"] = report.candidate.text if report.candidate else None
    return out
