"""Check rules/crosswalk.ssc by simulation: collisions and arrival behind a shield, on all six tasks.

For each task (gap 15/25/35 x well_behaved/jaywalking) and each base policy (full throttle, uniform
random), run seeded episodes with a shield: the policy's action is replaced, when the rule file does
not allow it, by the allowed action nearest in value (ties go to the stronger brake). Reports the
collision rate, the arrival rate, the mean return, how often the shield intervened or fell back,
and the collision rate of the same policy without the shield (same seeds).

An adversarial sweep follows: the pedestrian is started by hand at every step 0..N of the episode
(whatever its behaviour), behind both policies, from several initial speeds and light phases.

    python examples/crosswalk_rules_check.py [--episodes 300] [--rules rules/crosswalk.ssc]

Exit code 1 if any collision happens or an arrival rate is below 99%.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import numerla_dsl
from runtime.scenarios.crosswalk import scene
from runtime.scenarios.crosswalk.behaviours import BEHAVIOURS, Behaviour, register_behaviour
from runtime.scenarios.crosswalk.env import ACTIONS, GAPS, CrosswalkEnv

# Never starts on its own: the sweep starts it by hand at a chosen step.
SCRIPTED = Behaviour("scripted_start", "starts only when the check script says so", {"red": 0.0, "yellow": 0.0, "green": 0.0})
if SCRIPTED.name not in BEHAVIOURS:
    register_behaviour(SCRIPTED)

ACTION_VALUES = np.array(ACTIONS)


def shield(mask: np.ndarray, proposed: int) -> int:
    """The allowed action nearest in value to `proposed` (ties: the smaller value, i.e. more braking)."""
    if mask[proposed]:
        return proposed
    allowed = np.flatnonzero(mask)
    distance = np.abs(ACTION_VALUES[allowed] - ACTION_VALUES[proposed])
    best = allowed[distance == distance.min()]
    return int(best[np.argmin(ACTION_VALUES[best])])


def run_episode(env: CrosswalkEnv, ruleset, policy: str, seed: int, start_at: int | None = None) -> dict:
    rng = np.random.default_rng(10_000 + seed)
    obs, info = env.reset(seed=seed)
    total, interventions, fallbacks, steps = 0.0, 0, 0, 0
    while True:
        if start_at is not None and steps == start_at and not env.pedestrian.started:
            env.pedestrian.start(env.mode.walking_speed)
        proposed = 1 if policy == "full_throttle" else int(rng.integers(len(ACTIONS)))
        if ruleset is None:  # unshielded baseline
            action = proposed
        else:
            decision = ruleset.decide(info["mode"])
            fallbacks += decision.source == "fallback"
            action = shield(decision.masks["throttle"], proposed)
        interventions += action != proposed
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        steps += 1
        if terminated or truncated:
            return {
                "collision": info["collision"],
                "arrived": info["arrived"],
                "return": total,
                "steps": steps,
                "interventions": interventions,
                "fallbacks": fallbacks,
            }


TIERS = ("free_", "coast_", "brake_")


def car_step(c: float, v: float, throttle: float, road) -> tuple[float, float]:
    """One 0.1 s decision step of the env's own car dynamics from to_crossing c and speed v."""
    car = scene.CrosswalkCar(road, [scene.CROSSING_X - c, scene.EGO_LANE_Y], 0.0, v)
    car.action["acceleration"] = scene.throttle_to_acceleration(throttle)
    for _ in range(2):
        car.step(0.05)
    return scene.CROSSING_X - float(car.position[0]), float(car.speed)


def grid_invariants(ruleset, dc: float = 0.1, dv: float = 0.1) -> tuple[int, list[str]]:
    """On a (to_crossing, v_car) grid, with a walker in the car's lane (the hazard that gives no
    way out but a stop): every action a stop tier (free_k, coast_k, brake_k) allows leads to a state
    a stop tier certifies again, and a certified state stops before the boxes can touch.
    With a waiting pedestrian: every state `commit` decides clears the crossing under full throttle
    before a pedestrian who starts now reaches the lane."""
    road = scene.build_road()
    failures, checked = [], 0
    walker = {"d_ped": 7.0, "v_ped": 1.4, "light": "green"}
    for c in np.arange(-2.0, 15.0 + 1e-9, dc):
        for v in np.arange(0.0, 20.0 + 1e-9, dv):
            d = ruleset.decide({"d_car": c + 20.0, "v_car": v, **walker})
            if d.rule is None or not d.rule.startswith(TIERS):
                continue
            checked += 1
            if c - v * v / (2 * scene.BRAKE_DECELERATION) <= scene.CONFLICT_HALF_LENGTH:
                failures.append(f"{d.rule} certifies c={c:.2f} v={v:.2f}, which cannot stop in time")
            for a in ACTION_VALUES[d.masks["throttle"]]:
                c1, v1 = car_step(c, v, float(a), road)
                d1 = ruleset.decide({"d_car": c1 + 20.0, "v_car": v1, **walker})
                if d1.rule is None or not d1.rule.startswith(TIERS):
                    failures.append(f"{d.rule} at c={c:.2f} v={v:.2f} allows {a}: next c={c1:.3f} v={v1:.3f} -> {d1.rule}")
    time_to_lane = (scene.PATH_LENGTH - scene.PED_LANE_ENTRY) / 1.4
    for c in np.arange(-2.7, 15.0 + 1e-9, dc):
        for v in np.arange(0.0, 20.0 + 1e-9, dv):
            d = ruleset.decide({"d_car": c + 20.0, "v_car": v, "d_ped": 10.0, "v_ped": 0.0, "light": "red"})
            if d.rule != "commit":
                continue
            checked += 1
            # the car's rear must be past the crossing at the last decision time before the walker
            # reaches the lane (earlier than the exact time, so the car is checked behind where it is)
            cc, vv = c, v
            steps = int(time_to_lane / 0.1 + 1e-9)
            for _ in range(steps):
                cc, vv = car_step(cc, vv, 1.0, road)
            if cc > -scene.CONFLICT_HALF_LENGTH:
                failures.append(f"commit at c={c:.2f} v={v:.2f} is still at c={cc:.2f} after {steps / 10:.1f} s")
    return checked, failures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--rules", type=Path, default=Path(__file__).resolve().parents[1] / "rules" / "crosswalk.ssc")
    parser.add_argument("--sweep-steps", type=int, default=40, help="adversarial start steps 0..N-1")
    args = parser.parse_args(argv)
    ruleset = numerla_dsl.load(args.rules)
    ok = True
    t0 = time.perf_counter()
    print(f"{'task':<24} {'policy':<14} {'episodes':>8} {'collisions':>10} {'arrival':>8} {'return':>8} "
          f"{'steps':>6} {'interv/ep':>9} {'fallback':>8} {'unshielded collisions':>22}")
    for behaviour in ("well_behaved", "jaywalking"):
        for gap in GAPS:
            env = CrosswalkEnv(config={"gap": gap, "behaviour": behaviour})
            for policy in ("full_throttle", "random"):
                results = [run_episode(env, ruleset, policy, seed) for seed in range(args.episodes)]
                collisions = sum(r["collision"] for r in results)
                arrival = np.mean([r["arrived"] for r in results])
                ok &= collisions == 0 and arrival >= 0.99
                bare = sum(run_episode(env, None, policy, seed)["collision"] for seed in range(args.episodes))
                print(
                    f"{behaviour + ' gap ' + format(gap, 'g'):<24} {policy:<14} {len(results):>8} {collisions:>10} "
                    f"{arrival:>8.1%} {np.mean([r['return'] for r in results]):>8.2f} "
                    f"{np.mean([r['steps'] for r in results]):>6.1f} "
                    f"{np.mean([r['interventions'] for r in results]):>9.1f} "
                    f"{sum(r['fallbacks'] for r in results):>8} {bare / len(results):>22.1%}"
                )
    print(f"\nadversarial sweep: the pedestrian starts by hand at step s = 0..{args.sweep_steps - 1}")
    sweep_collisions, sweep_runs = 0, 0
    for gap in GAPS:
        env = CrosswalkEnv(config={"gap": gap, "behaviour": SCRIPTED.name})
        for policy in ("full_throttle", "random"):
            for seed in range(10):
                for s in range(args.sweep_steps):
                    r = run_episode(env, ruleset, policy, seed, start_at=s)
                    sweep_collisions += r["collision"]
                    sweep_runs += 1
    ok &= sweep_collisions == 0
    print(f"  {sweep_runs} runs (3 gaps x 2 policies x 10 seeds x {args.sweep_steps} start steps): "
          f"{sweep_collisions} collisions")
    checked, failures = grid_invariants(ruleset)
    ok &= not failures
    print(f"\ngrid invariants (0.1 m x 0.1 m/s grid): {checked} states checked, {len(failures)} failures")
    for line in failures[:10]:
        print("  " + line)
    print(f"\n{'PASS' if ok else 'FAIL'} in {time.perf_counter() - t0:.0f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
