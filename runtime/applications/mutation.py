"""Soundness of `numerla verify` against the simulator: mutants of the crosswalk rules.

Each mutant is one textual edit of the rules (a constant nudged, a rule moved, a bound loosened);
the safety model (dynamics, init, hazard, invariant) is left as it is. For every mutant:

* `verify` gives a verdict (proved / counterexample / unknown) and, when not proved, a trace: a run
  from `init` into the hazard (falsification or bounded model checking: `counterexample`), or else
  the SSC109 counterexample to induction (`unknown`);
* the simulation drives `numerla/Crosswalk-v0` behind the mutant's rules (`runtime.embedding.monitor`) with a
  full-throttle and a random policy, both pedestrian behaviours and all three gaps, and counts
  collisions and near misses (boxes closer than `NEAR_MISS` m);
* a trace is replayed in the env. A run from `init` is replayed as it is (`replay_counterexample`:
  the env put into the trace's mode when the pedestrian is first seen, then the trace's actions, the
  pedestrian starting when the trace's input says). A counterexample to induction starts in a mode
  that may be unreachable and ends merely outside the invariant, not in the hazard, so it is
  replayed adversarially (`replay`): the env is put into its first mode, the trace's actions are
  applied, then full throttle behind the mutant's rules, with the pedestrian starting at each of the
  next steps in turn. Either replay reports the smallest box gap it saw.

The contract checked (`tests/runtime/applications/test_mutation.py`, the full run in `python -m runtime.applications.mutation`):
no proved mutant collides, and every colliding mutant is not proved and has a trace that replays
to a collision or a near miss. `table` is the confusion table (verdict x collided in simulation).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

NEAR_MISS = 0.1  # m between the two boxes: closer than the shipped rules ever come (0.119 m, 120 episodes)
GAPS = (15.0, 25.0, 35.0)
BEHAVIOURS = ("well_behaved", "jaywalking")
POLICIES = ("full-throttle", "random")


@dataclass(frozen=True)
class Mutant:
    name: str
    kind: str  # "constant", "reorder", "loosen"
    old: str
    new: str
    after: str | None = None  # the edit applies to the first `old` after this text


MUTANTS: tuple[Mutant, ...] = (
    Mutant("commit_later", "constant", "to_crossing <= 1.15 * v_car - 0.155", "to_crossing <= 1.3 * v_car - 0.155"),
    Mutant("commit_offset", "constant", "to_crossing <= 1.15 * v_car - 0.155", "to_crossing <= 1.15 * v_car + 0.5"),
    Mutant("commit_walked", "constant", "d_ped >= 9.99", "d_ped >= 9.5"),
    Mutant("commit_earlier", "constant", "to_crossing <= 1.15 * v_car - 0.155", "to_crossing <= 1.0 * v_car - 0.155"),
    Mutant("clear_in_lane", "constant", "0 <= d_ped <= 5.6\n  allow throttle >= -0.25", "0 <= d_ped <= 6.0\n  allow throttle >= -0.25"),
    Mutant("clear_later", "constant", "0 <= d_ped <= 5.6\n  allow throttle >= -0.25", "0 <= d_ped <= 5.0\n  allow throttle >= -0.25"),
    Mutant("clear_slow_in_lane", "constant", "0 <= d_ped <= 5.6 and v_car < 2", "0 <= d_ped <= 7.0 and v_car < 2"),
    Mutant("passed_early", "constant", "when to_crossing <= -2.8", "when to_crossing <= -2.0"),
    Mutant("passed_late", "constant", "when to_crossing <= -2.8", "when to_crossing <= -3.5"),
    Mutant("walker_in_lane", "constant", "v_ped > 0 and d_ped > 8.3", "v_ped > 0 and d_ped > 7.0"),
    Mutant("walker_far", "constant", "v_ped > 0 and d_ped > 8.3", "v_ped > 0 and d_ped > 9.0"),
    Mutant("brake_5_short", "constant", "0.7125 * v_car + 1.025", "0.7125 * v_car + 0.0"),
    Mutant("brake_10_short", "constant", "1.3375 * v_car - 3.975", "1.3375 * v_car - 5.0"),
    Mutant("brake_0_in_zone", "constant", "0.0875 * v_car + 2.9", "0.0875 * v_car + 2.5"),
    Mutant("brake_3_long", "constant", "0.4625 * v_car + 2.15", "0.4625 * v_car + 2.6"),
    Mutant("free_5_short", "constant", "0.8625 * v_car + 1.0807", "0.8625 * v_car + 0.5"),
    Mutant("free_12_short", "constant", "1.7375 * v_car - 6.7943", "1.7375 * v_car - 7.5"),
    Mutant("coast_7_short", "constant", "1.0625 * v_car - 0.6", "1.0625 * v_car - 1.2"),
    Mutant("coast_15_long", "constant", "2.0625 * v_car - 12.1", "2.0625 * v_car - 11.0"),
    Mutant("free_0_long", "constant", "0.2375 * v_car + 2.9557", "0.2375 * v_car + 3.5"),
    Mutant("walker_first", "reorder", "", "", after="walking_committed"),
    Mutant("commit_last", "reorder", "", "", after="commit"),
    Mutant("clear_first", "reorder", "", "", after="clear"),
    Mutant("passed_last", "reorder", "", "", after="passed"),
    Mutant("coast_before_free", "reorder", "", "", after="coast"),
    Mutant("brake_before_free", "reorder", "", "", after="brake"),
    Mutant("brake_8_partial", "loosen", "allow throttle == -1.0", "allow throttle <= -0.5", after="rule brake_8:"),
    Mutant("coast_4_throttle", "loosen", "allow throttle <= 0", "allow throttle <= 0.25", after="rule coast_4:"),
    Mutant("free_9_any", "loosen", "allow throttle >= -0.25", "allow *", after="rule free_9:"),
    Mutant("otherwise_coast", "loosen", "otherwise allow throttle == -1.0", "otherwise allow throttle <= 0"),
    Mutant("passed_any", "loosen", "allow throttle >= 0", "allow *", after="rule passed"),
    Mutant("commit_half", "loosen", "allow throttle == 1.0", "allow throttle >= 0.5", after="rule commit"),
    Mutant("walker_quarter", "loosen", "allow throttle == 1.0", "allow throttle >= 0.25", after="rule walking_committed"),
    Mutant("clear_slow_any", "loosen", "allow throttle >= 0.25", "allow *", after="rule clear_slow"),
)


def _rule_blocks(text: str) -> tuple[str, list[str], str]:
    """(before the first rule, the rule blocks (each from its `rule` line to the next), the rest
    from `otherwise` on)."""
    import re

    starts = [m.start() for m in re.finditer(r"^rule ", text, flags=re.M)]
    end = re.search(r"^otherwise ", text, flags=re.M)
    assert starts and end is not None
    bounds = starts + [end.start()]
    blocks = [text[a:b].rstrip("\n") + "\n\n" for a, b in zip(bounds, bounds[1:])]
    return text[: starts[0]], blocks, text[end.start():]


def _reorder(text: str, which: str) -> str:
    head, blocks, tail = _rule_blocks(text)
    names = [b.split()[1].rstrip(":") for b in blocks]
    if which in ("walking_committed", "clear"):  # move it to the top
        i = names.index(which)
        blocks.insert(0, blocks.pop(i))
    elif which == "commit":  # after every band
        i = names.index("commit")
        blocks.append(blocks.pop(i))
        blocks.insert(len(blocks) - 1, blocks.pop())  # keep walking_committed last
        w = [b.split()[1].rstrip(":") for b in blocks].index("walking_committed")
        blocks.append(blocks.pop(w))
    elif which == "passed":
        i = names.index("passed")
        blocks.insert(len(blocks) - 1, blocks.pop(i))
    else:  # "coast" / "brake": that band family moves in front of the free bands
        moving = [b for b, n in zip(blocks, names) if n.startswith(which + "_")]
        rest = [b for b, n in zip(blocks, names) if not n.startswith(which + "_")]
        first_free = next(i for i, b in enumerate(rest) if b.split()[1].startswith("free_"))
        blocks = rest[:first_free] + moving + rest[first_free:]
    return head + "".join(blocks) + tail


def apply(text: str, m: Mutant) -> str:
    """The mutant's text; ValueError if its edit does not apply (the rules changed)."""
    if m.kind == "reorder":
        out = _reorder(text, m.after or "")
    else:
        at = text.index(m.after) if m.after else 0
        i = text.find(m.old, at)
        if i < 0:
            raise ValueError(f"mutant {m.name}: `{m.old}` not found")
        out = text[:i] + m.new + text[i + len(m.old):]
    if out == text:
        raise ValueError(f"mutant {m.name} changes nothing")
    return out


# -------------------------------------------------------------------------------------------------
# Simulation
# -------------------------------------------------------------------------------------------------


def box_gap(env) -> float:
    """The distance between the car's and the pedestrian's boxes (negative: they overlap) [m]."""
    from runtime.scenarios.crosswalk import scene

    e = env.unwrapped
    dx = abs(e.vehicle.position[0] - e.pedestrian.position[0]) - (scene.CAR_LENGTH + scene.PED_SIZE) / 2
    dy = abs(e.vehicle.position[1] - e.pedestrian.position[1]) - (scene.CAR_WIDTH + scene.PED_SIZE) / 2
    return float(max(dx, dy))


@dataclass
class Simulation:
    episodes: int = 0
    collisions: int = 0
    near_misses: int = 0
    arrivals: int = 0
    min_gap: float = float("inf")
    first_collision: dict[str, Any] | None = None


def simulate(ruleset, episodes: int, seed: int = 0) -> Simulation:
    """`episodes` spread evenly over policies x behaviours x gaps, behind the ruleset's monitor."""
    import gymnasium as gym
    import numpy as np

    import runtime  # noqa: F401
    from runtime.embedding.monitor import Monitor

    monitor = Monitor(ruleset)
    control = ruleset.ir.controls[0]
    full = max(range(len(control.choices)), key=lambda i: control.choices[i])
    cells = [(p, b, g) for p in POLICIES for b in BEHAVIOURS for g in GAPS]
    out = Simulation()
    envs: dict[tuple[str, float], Any] = {}
    for k in range(episodes):
        policy, behaviour, gap = cells[k % len(cells)]
        env = envs.get((behaviour, gap))
        if env is None:
            env = envs[(behaviour, gap)] = gym.make("numerla/Crosswalk-v0", config={"gap": gap, "behaviour": behaviour})
        episode_seed = seed + k
        rng = np.random.default_rng(episode_seed)
        _, info = env.reset(seed=episode_seed)
        gap_seen = float("inf")
        while True:
            proposal = full if policy == "full-throttle" else int(rng.integers(len(control.choices)))
            applied, _ = monitor.filter(info["mode"], proposal)
            _, _, terminated, truncated, info = env.step(applied)
            gap_seen = min(gap_seen, box_gap(env))
            if terminated or truncated:
                break
        out.episodes += 1
        out.min_gap = min(out.min_gap, gap_seen)
        if info["collision"]:
            out.collisions += 1
            if out.first_collision is None:
                out.first_collision = {"policy": policy, "behaviour": behaviour, "gap": gap, "seed": episode_seed}
        elif gap_seen < NEAR_MISS:
            out.near_misses += 1
        out.arrivals += bool(info["arrived"])
    for env in envs.values():
        env.close()
    return out


# -------------------------------------------------------------------------------------------------
# Replaying a trace in the env
# -------------------------------------------------------------------------------------------------


def _put(env, mode: dict[str, Any], pace: float) -> None:
    """Put the env into the mode (car, pedestrian, light) of a trace step."""
    from runtime.scenarios.crosswalk import scene
    from runtime.scenarios.crosswalk.behaviours import Behaviour

    e = env.unwrapped
    e.vehicle.position[0] = scene.DESTINATION_X - float(mode["d_car"])
    e.vehicle.speed = float(mode["v_car"])
    ped = e.pedestrian
    d_ped, v_ped = float(mode["d_ped"]), float(mode["v_ped"])
    pace = v_ped if v_ped > 0 else pace  # a walker keeps its pace (the env resets it every step)
    e.mode = Behaviour("replay", "starts when the replay says", {"red": 0.0, "yellow": 0.0, "green": 0.0}, walking_speed=pace)
    if d_ped >= 0:
        ped.travelled = ped.path_length - d_ped
        ped.position[1] = (scene.NEAR_KERB_Y + ped.path_length - 9.0) + ped.sign * ped.travelled
        if v_ped > 0:
            ped.start(v_ped)
        elif d_ped == 0:
            ped.started = ped.arrived = True
    if mode["light"] != "unseen":
        light = e.light
        light.tick = next(end for end, color in light._bounds if color == mode["light"]) - 1
        light.color = mode["light"]
    e._update_observation(first=True)


@dataclass
class Replay:
    collided: bool
    min_gap: float
    start: int | None  # the step at which the pedestrian was made to start (None: as in the trace)


def _walk(env, pace: float) -> None:
    """Start the (waiting) pedestrian now at `pace` and keep that pace (the env resets a walker's
    pace to its behaviour's every step)."""
    from runtime.scenarios.crosswalk.behaviours import Behaviour

    e = env.unwrapped
    e.mode = Behaviour("replay", "starts when the replay says", {"red": 0.0, "yellow": 0.0, "green": 0.0}, walking_speed=pace)
    e.pedestrian.start(pace)


def replay_counterexample(ruleset, trace_json: list[dict[str, Any]], after: int = 5) -> Replay:
    """Replay a run from `init` (bounded model checking or falsification) as it is: the env is put
    into the trace's mode at the first step the pedestrian is seen (before that the model leaves the
    pedestrian unobserved, and the env cannot be told where an unseen one is), then every step
    applies the trace's action and starts the waiting pedestrian when the trace's input says so
    (`go = walk` at its `pace`), then `after` steps of full throttle behind the rules follow. The
    light is left to the env's cycle: no crosswalk rule reads its colour."""
    import gymnasium as gym

    import runtime  # noqa: F401
    from runtime.embedding.monitor import Monitor

    monitor = Monitor(ruleset)
    control = ruleset.ir.controls[0]
    full = max(range(len(control.choices)), key=lambda i: control.choices[i])
    seen = next((t for t, s in enumerate(trace_json) if s["mode"]["light"] != "unseen"), 0)
    env = gym.make("numerla/Crosswalk-v0", config={"gap": 35.0})
    env.reset(seed=0)
    first = trace_json[seen]
    _put(env, first["mode"], float((first.get("inputs") or {}).get("pace", 1.4)))
    e = env.unwrapped
    info = e._info(None)
    gap, start, pending = box_gap(env), None, None
    steps = trace_json[seen:-1]
    for t in range(len(steps) + after):
        if t < len(steps):
            inputs = steps[t].get("inputs") or {}
            if not e.pedestrian.started and (inputs.get("go") == "walk" or pending is not None):
                _walk(env, float(inputs.get("pace", 1.4)) if inputs.get("go") == "walk" else pending)
                start = seen + t
            # a start inside the decision step (`go@1`: bounded model checking) waits for the next one
            pending = float(inputs.get("pace@1", 1.4)) if inputs.get("go@1") == "walk" and not e.pedestrian.started else None
            value = float(steps[t]["action"][control.name])
            applied = _nearest_index(control, value)
        else:
            applied, _ = monitor.filter(info["mode"], full)
        _, _, terminated, truncated, info = env.step(applied)
        gap = min(gap, box_gap(env))
        if info["collision"] or terminated or truncated:
            break
    env.close()
    return Replay(bool(info["collision"]), gap, start)


def _nearest_index(control: Any, value: float) -> int:
    """The index of the control's choice nearest a trace's action value (traces print floats)."""
    return min(range(len(control.choices)), key=lambda i: abs(float(control.choices[i]) - value))


def replay(ruleset, trace_json: list[dict[str, Any]], horizon: int = 80) -> Replay:
    """Replay a trace (its first mode, its actions, then full throttle behind the rules); a waiting
    pedestrian is made to start at each step 0..horizon/2 in turn; the closest approach wins."""
    import gymnasium as gym

    import runtime  # noqa: F401
    from runtime.embedding.monitor import Monitor

    monitor = Monitor(ruleset)
    control = ruleset.ir.controls[0]
    full = max(range(len(control.choices)), key=lambda i: control.choices[i])
    first = trace_json[0]["mode"]
    actions = [s["action"][control.name] for s in trace_json if s.get("action")]
    waiting = float(first["v_ped"]) <= 0 and float(first["d_ped"]) != 0
    starts: Iterable[int | None] = range(0, horizon // 2) if waiting else [None]
    best = Replay(False, float("inf"), None)
    env = gym.make("numerla/Crosswalk-v0", config={"gap": 35.0})
    for start in starts:
        env.reset(seed=0)
        _put(env, first, 1.4)
        e = env.unwrapped
        info = e._info(None)
        gap = box_gap(env)
        for t in range(horizon):
            if start is not None and t == start and not e.pedestrian.started:
                e.pedestrian.start(1.4)
            if t < len(actions):
                index = _nearest_index(control, float(actions[t]))
                applied, _ = monitor.filter(info["mode"], index)
            else:
                applied, _ = monitor.filter(info["mode"], full)
            _, _, terminated, truncated, info = env.step(applied)
            gap = min(gap, box_gap(env))
            if info["collision"] or terminated or truncated:
                break
        if info["collision"] or gap < best.min_gap:
            best = Replay(bool(info["collision"]), gap, start)
        if best.collided:
            break
    env.close()
    return best


# -------------------------------------------------------------------------------------------------
# The whole run
# -------------------------------------------------------------------------------------------------


@dataclass
class Row:
    mutant: str
    kind: str
    verdict: str
    method: str
    verify_seconds: float
    episodes: int
    collisions: int
    near_misses: int
    arrivals: int
    min_gap: float
    trace_kind: str | None = None  # "falsification" / "bmc" (runs from init) or "induction" (a counterexample to induction)
    trace_steps: int | None = None
    replay_collided: bool | None = None
    replay_min_gap: float | None = None
    first_collision: dict[str, Any] | None = field(default=None)


# Falsification runs per mutant (still bounded by its share of `timeout`): at seed 0 the first run of
# free_12_short's model that reaches the hazard is run 3200, so 3000 left it `unknown` with no trace.
FALSIFY_RUNS = 30000


def run_mutant(text: str, m: Mutant, episodes: int, timeout: float = 60.0, seed: int = 0, horizon: int = 3,
               falsify: int = FALSIFY_RUNS) -> Row:
    from numerla_dsl.compiled import Ruleset
    from numerla_dsl.frontend import check_with_safety
    from numerla_dsl.verify.pipeline import VerifyOptions, verify

    mutated = apply(text, m)
    ruleset_ir, model, diags = check_with_safety(mutated, f"{m.name}.ssc")
    if ruleset_ir is None:
        raise ValueError(f"mutant {m.name} does not compile: {[d.message for d in diags]}")
    result = verify(ruleset_ir, model, f"{m.name}.ssc",
                    VerifyOptions(horizon=horizon, k=2, timeout=timeout, falsify=falsify, seed=seed))
    ruleset = Ruleset.from_ir(ruleset_ir)
    sim = simulate(ruleset, episodes, seed)
    row = Row(m.name, m.kind, result.verdict, result.method, round(result.seconds, 2), sim.episodes, sim.collisions,
              sim.near_misses, sim.arrivals, round(sim.min_gap, 3), first_collision=sim.first_collision)
    if result.verdict != "proved" and result.trace is not None:
        trace = result.trace.to_json()
        if result.verdict == "counterexample":  # a run from init into the hazard: replayed as it is
            row.trace_kind = "falsification" if result.method.startswith("falsification") else "bmc"
            rep = replay_counterexample(ruleset, trace)
        else:  # a counterexample to induction: its mode may be unreachable; the pedestrian starts adversarially
            row.trace_kind = "induction"
            rep = replay(ruleset, trace)
        row.replay_collided, row.replay_min_gap = rep.collided, round(rep.min_gap, 3)
        row.trace_steps = len(trace) - 1
    return row


def table(rows: list[Row]) -> dict[str, dict[str, int]]:
    """verdict -> {"collides": n, "no collision": n}."""
    out = {v: {"collides": 0, "no collision": 0} for v in ("proved", "counterexample", "unknown")}
    for r in rows:
        out[r.verdict]["collides" if r.collisions else "no collision"] += 1
    return out


def run(path: str, episodes: int, mutants: Iterable[Mutant] = MUTANTS, progress: Callable[[str], None] | None = None,
        command: str | None = None) -> dict[str, Any]:
    text = Path(path).read_text()
    rows = []
    start = time.monotonic()
    for m in mutants:
        rows.append(run_mutant(text, m, episodes))
        if progress is not None:
            progress(m.name)
    return {"rules": path, "episodes_per_mutant": episodes, "seconds": round(time.monotonic() - start, 1), "command": command,
            "near_miss_m": NEAR_MISS, "table": table(rows), "rows": [asdict(r) for r in rows]}


def markdown(doc: dict[str, Any]) -> str:
    t = doc["table"]
    lines = [
        "# Mutation test: `numerla verify` against the simulator",
        "",
        f"Rules: `{doc['rules']}`; {len(doc['rows'])} mutants; {doc['episodes_per_mutant']} episodes each (full-throttle and "
        f"random policies x well-behaved and jaywalking pedestrians x gaps 15/25/35 m); near miss: boxes within "
        f"{doc['near_miss_m']} m. Command: `{doc.get('command') or 'python -m runtime.applications.mutation --episodes ' + str(doc['episodes_per_mutant'])}` ({doc['seconds']} s).",
        "",
        "| verdict | collides in simulation | no collision |",
        "|---|---|---|",
        *[f"| {v} | {c['collides']} | {c['no collision']} |" for v, c in t.items()],
        "",
        "Traces: `falsification` / `bmc` are runs from `init` into the hazard (verdict counterexample), replayed in the env "
        "as they are; `induction` is the SSC109 counterexample to induction (verdict unknown): a mode inside the invariant "
        "(possibly unreachable) whose next mode leaves the invariant, which need not be a collision, replayed with the "
        "pedestrian starting adversarially. Depth: decision steps of the trace.",
        "",
        "| mutant | kind | verdict | collisions | near misses | arrivals | trace (depth) | replay: collided / min gap (m) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in doc["rows"]:
        rep = "" if r["replay_collided"] is None else f"{r['replay_collided']} / {r['replay_min_gap']}"
        lines.append(f"| {r['mutant']} | {r['kind']} | {r['verdict']} | {r['collisions']} | {r['near_misses']} | "
                     f"{r['arrivals']}/{r['episodes']} | {_trace_cell(r)} | {rep} |")
    return "\n".join(lines) + "\n"


def _trace_cell(r: dict[str, Any]) -> str:
    if not r["trace_kind"]:
        return ""
    return f"{r['trace_kind']} ({r['trace_steps']})" if r.get("trace_steps") is not None else r["trace_kind"]


def main() -> None:
    import argparse
    import sys

    from numerla_dsl.atomic_write import atomic_write_text

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rules", default="tests/numerla_dsl/verify/crosswalk_v1.ssc")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--out", default="docs/results/mutation")
    parser.add_argument("--only", default=None, help="comma-separated mutant names (default: all)")
    args = parser.parse_args()
    from rich.progress import Progress

    chosen = MUTANTS
    if args.only:
        names = args.only.split(",")
        unknown = sorted(set(names) - {m.name for m in MUTANTS})
        if unknown:
            parser.error(f"unknown mutant(s): {', '.join(unknown)}")
        chosen = tuple(m for m in MUTANTS if m.name in names)
    with Progress() as bar:
        task = bar.add_task("mutants", total=len(chosen))
        doc = run(args.rules, args.episodes, chosen, progress=lambda name: bar.advance(task),
                  command="python -m runtime.applications.mutation " + " ".join(sys.argv[1:]))
    atomic_write_text(args.out + ".json", json.dumps(doc, indent=2) + "\n")
    atomic_write_text(args.out + ".md", markdown(doc))
    print(markdown(doc))


if __name__ == "__main__":
    main()
