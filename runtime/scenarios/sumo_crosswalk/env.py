"""`SumoCrosswalkEnv` (`numerla/SumoCrosswalk-v0`): the crosswalk task on Eclipse SUMO.

The same task as `numerla/Crosswalk-v0` (`runtime.scenarios.crosswalk.env`), in a world nobody here wrote:
the road, the signal program and the pedestrian's walking, waiting and jaywalking are SUMO's.

* Network: `runtime.scenarios.sumo_crosswalk.network` (plain-XML sources, netconvert at first use, cached):
  a straight two-lane road with 2 m sidewalks and one signalised 3 m zebra crossing at x = 60.
  The crossing's position and kerbs are read from the built network, not assumed.
* Car: a SUMO vehicle (5 m x 2 m) controlled through acceleration (`vehicle.setAcceleration`,
  the same 7 actions and accelerations as Crosswalk-v0, top speed 20 m/s), with SUMO's own safety
  checks off (`speedMode 0`: no safe-speed, no red-light or right-of-way braking), so it can hit
  the pedestrian. It starts `gap` metres (centre to the crossing line) before the crossing at a
  speed uniform in `initial_speed`; it arrives when its centre is 20 m past the crossing line.
* Pedestrian: a SUMO person (striping model) who walks from the near sidewalk to the far one over
  the crossing, typed by the behaviour:
  - `well_behaved`: SUMO's default junction model: it walks to the kerb at once, waits for the
    pedestrian green, and (SUMO's model, unlike ours) also waits for a car about to pass;
  - `jaywalking`: it stands on the sidewalk for a random time (geometric, 0.03 per 0.1 s step, the
    same law as Crosswalk-v0's jaywalker), then crosses whatever the signal and the car, through
    SUMO's junction-model parameters (`jmDriveAfterRedTime`, `jmIgnoreFoeProb`,
    `jmIgnoreFoeSpeed`; see `network/crosswalk.add.xml`).
* Signal: SUMO's program (red 6 s, green 5 s, yellow 2 s for pedestrians), from a uniformly random
  point of its cycle.
* Time: SUMO steps of 0.05 s (ballistic update), decisions at 10 Hz.

Observation and `info["mode"]`: exactly those of Crosswalk-v0 (`[d_car, d_ped, v_car, v_ped,
light]` now and one step back; pedestrian and light read -1 until the car's centre is within 15 m
of the crossing line). `d_ped` is the pedestrian's distance across the road to 1 m beyond the far
kerb, clipped to [0, 10] (10 while it stands 1 m or more behind the near kerb; SUMO's pedestrian
waits right at the kerb, where it reads 9); 0 once it has arrived. `v_ped` is its speed towards the
far side (0 while it waits or walks along the sidewalk).

Collisions: SUMO's own detection (`--collision.check-junctions`, which covers pedestrians on the
crossing; `--collision.action warn`; no min-gap) ends the episode. Every SUMO step is also checked
with our geometric overlap test of the two boxes; `info["collision_check"]` holds both verdicts
so far in the episode (`sumo`, `geometric`) and the number of SUMO steps where they differed
(`disagreeing_steps`). Measured: SUMO reports a moving car's hit one step (0.05 s) after the boxes
first overlap, and lets a pedestrian who side-steps into a stopped car touch it by a few centimetres;
episode verdicts that differ are counted by the experiment (`collision_disagreement`).

Reward, termination, truncation (25 s) and `info["cost"]`: as Crosswalk-v0.

Processes: libsumo runs one simulation per process. The env with `connection="libsumo"` (the
default, about 10x faster) takes that simulation and holds it until `close()`; a second live libsumo
env in the same process is refused with a message. Several envs in one process (PPO steps six at
once) use `connection="traci"`: each talks to its own `sumo` over TraCI. The experiment runs one env
per worker process.
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
import weakref
from typing import Any, Mapping

import gymnasium as gym
import numpy as np

from runtime.scenarios.crosswalk import scene
from runtime.scenarios.crosswalk.reward import fill_reward_terms
from runtime.scenarios.crosswalk.behaviours import JAYWALK_START_PROBABILITY, KNOWN_MODES
from runtime.scenarios.crosswalk.env import ACTIONS, LIGHT_NAMES, UNSEEN, CrosswalkObservation, mode_of
from runtime.scenarios.sumo_crosswalk import network

STEP_LENGTH = 0.05  # [s] SUMO's step: two per decision
CROSSING_LANE = ":C_c0_0"  # netconvert's id of the crossing at node C
TLS = "C"
CAR, PERSON = "ego", "pedestrian"
DEPART_EDGE, ARRIVAL_EDGE = "in", "back_out"  # near sidewalk -> far sidewalk (lane 0 of each)
DEPART_POS = 58.0  # [m] along "in": 2 m before the crossing's centre line, on the sidewalk
ARRIVAL_POS = 0.5  # [m] along "back_out", just past the crossing
SIDEWALK_BEYOND = 1.0  # d_ped counts to this far beyond the far kerb (scene.SIDEWALK_SETBACK)
PATH_LENGTH = 10.0  # the largest d_ped (scene.PATH_LENGTH)
_LIGHT_OF_STATE = {"r": "red", "y": "yellow", "G": "green", "g": "green"}

_libsumo_owner: "weakref.ReferenceType[SumoCrosswalkEnv] | None" = None


def _constants() -> Any:
    import traci.constants

    return traci.constants


class SumoCrosswalkEnv(gym.Env):
    """The crosswalk task on SUMO. See the module docstring for the full contract."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.config = self.default_config()
        self.configure(config)
        self.action_space = gym.spaces.Discrete(len(ACTIONS))
        self.observation_space = CrosswalkObservation(self).space()  # the very same Box
        self._conn: Any = None  # the libsumo module or a TraCI connection
        self._label = f"numerla-{id(self)}"
        self._geometry: tuple[float, float, float] | None = None  # crossing x, near kerb y, far kerb y
        self._now: list[float] = [0.0] * 5
        self._prev: list[float] = [0.0] * 5
        self._figure: Any = None

    # ----------------------------------------------------------------- configuration
    @staticmethod
    def default_config() -> dict:
        return {
            "gap": 25.0,
            "behaviour": "well_behaved",
            "initial_speed": [6.0, 10.0],  # [m/s], uniform
            "duration": 25.0,  # [s] time limit
            "reward": {"speed": 0.1, "distance": 0.1, "collision": -10.0, "arrival": 5.0},
            "policy_frequency": 10,
            "connection": "libsumo",  # or "traci" (several envs in one process)
            "start_time": None,  # [s] a jaywalker's wait before it walks; None: random (geometric)
        }

    def configure(self, config: Mapping | None) -> None:
        merged = copy.deepcopy(self.config)
        for key, value in (config or {}).items():
            if key not in merged:
                raise ValueError(f"unknown SUMO crosswalk config key {key!r}; keys: {', '.join(merged)}")
            if key == "reward":
                unknown = sorted(set(value) - set(merged["reward"]))
                if unknown:
                    raise ValueError(f"unknown reward weight(s) {unknown}")
                merged["reward"].update(value)
            else:
                merged[key] = copy.deepcopy(value)
        gap = float(merged["gap"])
        if not 3.0 <= gap <= 55.0:
            raise ValueError(f"gap must be in [3, 55] m (tasks use 15, 25, 35), got {gap}")
        if merged["behaviour"] not in KNOWN_MODES:
            raise ValueError(
                f"behaviour {merged['behaviour']!r} has no SUMO pedestrian type; SUMO knows {', '.join(KNOWN_MODES)}"
            )
        lo, hi = (float(x) for x in merged["initial_speed"])
        if not 0.0 <= lo <= hi <= scene.CAR_MAX_SPEED:
            raise ValueError(f"initial_speed must be [lo, hi] with 0 <= lo <= hi <= {scene.CAR_MAX_SPEED}")
        if merged["start_time"] is not None and not 0.0 <= float(merged["start_time"]) <= float(merged["duration"]):
            raise ValueError(f"start_time must be None or in [0, duration] s, got {merged['start_time']!r}")
        if merged["connection"] not in ("libsumo", "traci"):
            raise ValueError(f"connection must be 'libsumo' or 'traci', got {merged['connection']!r}")
        if getattr(self, "_conn", None) is not None and merged["connection"] != self.config["connection"]:
            raise ValueError("the connection cannot change while the simulation runs; close() first")
        self.config = merged

    # ----------------------------------------------------------------- the simulation
    def _sumo_args(self, seed: int) -> list[str]:
        return [
            "--net-file", str(network.network_path()), "--additional-files", str(network.ADDITIONAL),
            "--step-length", str(STEP_LENGTH), "--step-method.ballistic", "true",
            "--collision.check-junctions", "true", "--collision.action", "warn",
            "--collision.mingap-factor", "0", "--time-to-teleport", "-1",
            "--pedestrian.model", "striping", "--seed", str(seed),
            "--no-step-log", "true", "--no-warnings", "true", "--xml-validation", "never",
        ]  # fmt: skip

    def _load(self, seed: int) -> None:
        """Start this env's simulation, or reload it: every episode is a fresh, seeded SUMO run."""
        global _libsumo_owner
        args = self._sumo_args(seed)
        if self._conn is not None:
            self._conn.load(args)
            return
        if self.config["connection"] == "traci":
            import traci
            from sumolib import checkBinary

            with contextlib.redirect_stdout(io.StringIO()):  # traci prints "Retrying" while sumo starts
                traci.start([checkBinary("sumo"), *args], label=self._label)
            self._conn = traci.getConnection(self._label)
            return
        import libsumo

        owner = _libsumo_owner() if _libsumo_owner is not None else None
        if owner is not None and owner is not self and owner._conn is not None:
            raise RuntimeError(
                "libsumo runs one simulation per process and another SumoCrosswalkEnv holds it: close() "
                "that env first, run one env per process, or pass config={'connection': 'traci'}"
            )
        if libsumo.simulation.isLoaded():  # left by an env that was dropped without close()
            libsumo.load(args)
        else:
            libsumo.start(["sumo", *args])
        self._conn = libsumo
        _libsumo_owner = weakref.ref(self)

    def close(self) -> None:
        global _libsumo_owner
        if self._conn is not None:
            try:
                self._conn.close()
            finally:
                self._conn = None
                if _libsumo_owner is not None and _libsumo_owner() is self:
                    _libsumo_owner = None
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: the modules may be gone already
            pass

    # ----------------------------------------------------------------- episode
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        if seed is not None:
            self.action_space.seed(seed)
        if options and "config" in options:
            self.configure(options["config"])
        rng = self.np_random
        c = self.config
        self._load(int(rng.integers(2**31 - 1)))
        sim = self._conn
        if self._geometry is None:
            shape = sim.lane.getShape(CROSSING_LANE)
            ys = [p[1] for p in shape]
            self._geometry = (float(shape[0][0]), min(ys), max(ys))
        crossing_x, near_kerb, far_kerb = self._geometry
        self.crossing_x = crossing_x
        self.destination_x = crossing_x + scene.DESTINATION_AFTER
        self._far_end = far_kerb + SIDEWALK_BEYOND  # d_ped = far_end - y
        self.near_kerb, self.far_kerb = near_kerb, far_kerb
        lo, hi = (float(x) for x in c["initial_speed"])
        speed = float(rng.uniform(lo, hi))
        front = crossing_x - float(c["gap"]) + scene.CAR_LENGTH / 2
        sim.vehicle.add(CAR, "through", typeID="car", depart="0", departPos=f"{front:.6f}",
                        departSpeed=f"{speed:.6f}", departLane="best")  # fmt: skip
        self.behaviour = str(c["behaviour"])
        sim.person.add(PERSON, DEPART_EDGE, DEPART_POS, depart=0, typeID=f"ped_{self.behaviour}")
        if self.behaviour == "jaywalking":
            # The same start law as Crosswalk-v0's jaywalker: a start hazard of 0.03 per 0.1 s step.
            wait = 0.1 * (int(rng.geometric(JAYWALK_START_PROBABILITY)) - 1)  # drawn always: same stream
            if c["start_time"] is not None:  # a chosen start (the adversarial sweep)
                wait = float(c["start_time"])
            if wait > 0:
                sim.person.appendWaitingStage(PERSON, wait, "waits on the sidewalk")
        sim.person.appendWalkingStage(PERSON, [DEPART_EDGE, ARRIVAL_EDGE], arrivalPos=ARRIVAL_POS)
        sim.simulationStep()  # inserts the car and the person where they were put (they do not move)
        sim.vehicle.setSpeedMode(CAR, 0)  # SUMO's safety checks off: collisions are possible
        sim.vehicle.setLaneChangeMode(CAR, 0)
        # Subscriptions: each SUMO step sends what we read in one answer (TraCI: one round trip, not ten).
        k = _constants()
        sim.vehicle.subscribe(CAR, [k.VAR_POSITION, k.VAR_SPEED])
        sim.person.subscribe(PERSON, [k.VAR_POSITION, k.VAR_SPEED, k.VAR_ANGLE, k.VAR_ROAD_ID])
        sim.trafficlight.subscribe(TLS, [k.TL_RED_YELLOW_GREEN_STATE])
        sim.simulation.subscribe([k.VAR_COLLIDING_VEHICLES_IDS])
        self._set_random_phase(int(rng.integers(self._cycle_ticks())))
        self._link = self._crossing_link()
        self.decision_steps = 0
        self.collision = self.arrived = False
        self.collision_sumo = self.collision_geometric = False
        self.collision_disagreements = 0
        self.pedestrian_started = self.pedestrian_arrived = False
        self._max_steps = int(round(float(c["duration"]) * int(c["policy_frequency"])))
        w = c["reward"]
        self._w = (float(w["speed"]), float(w["distance"]), float(w["collision"]), float(w["arrival"]))
        self._d0 = float(c["gap"]) + scene.DESTINATION_AFTER
        self._reward_terms = {"speed": 0.0, "distance": 0.0, "collision": 0.0, "arrival": 0.0}
        self._read_state()
        self._update_observation(first=True)
        obs = np.array(self._now + self._prev, dtype=np.float32)
        return obs, self._info(None)

    def _cycle_ticks(self) -> int:
        logic = self._conn.trafficlight.getAllProgramLogics(TLS)[0]
        self._phase_durations = [float(p.duration) for p in logic.phases]
        return int(round(sum(self._phase_durations) * int(self.config["policy_frequency"])))

    def _set_random_phase(self, tick: int) -> None:
        """Start the program `tick` decision steps into its cycle (uniform, as Crosswalk-v0's light)."""
        t = tick / float(self.config["policy_frequency"])
        end = 0.0
        for index, duration in enumerate(self._phase_durations):
            end += duration
            if t < end - 1e-9:
                self._conn.trafficlight.setPhase(TLS, index)
                self._conn.trafficlight.setPhaseDuration(TLS, end - t)
                return

    def _crossing_link(self) -> int:
        for index, links in enumerate(self._conn.trafficlight.getControlledLinks(TLS)):
            if any(CROSSING_LANE in link for link in links):
                return index
        raise RuntimeError(f"traffic light {TLS} controls no link of {CROSSING_LANE}; rebuild the network")

    def step(self, action: int | np.integer) -> tuple[np.ndarray, float, bool, bool, dict]:
        index = int(action)
        if not 0 <= index < len(ACTIONS) or index != action:
            raise ValueError(f"action must be an integer in [0, {len(ACTIONS) - 1}], got {action!r}")
        if self._conn is None:
            raise RuntimeError("call reset() before step()")
        sim = self._conn
        dt = 1.0 / float(self.config["policy_frequency"])
        a = scene.throttle_to_acceleration(ACTIONS[index])
        if a > 0:  # speedMode 0 also lifts the type's top speed: hold it ourselves
            a = min(a, max(scene.CAR_MAX_SPEED - self.car_speed, 0.0) / dt)
        sim.vehicle.setAcceleration(CAR, a, dt)
        for _ in range(int(round(dt / STEP_LENGTH))):
            sim.simulationStep()
            self._read_state()
            sumo_hit = CAR in self._colliding and any(
                {col.collider, col.victim} == {CAR, PERSON} for col in sim.simulation.getCollisions()
            )
            geometric_hit = self._boxes_overlap()
            self.collision_sumo |= sumo_hit
            self.collision_geometric |= geometric_hit
            self.collision_disagreements += int(sumo_hit != geometric_hit)
            if sumo_hit:
                self.collision = True
                break
        self.decision_steps += 1
        d_after = self.destination_x - self.car_x
        self.arrived = (not self.collision) and d_after <= 0.0
        reward = fill_reward_terms(self._reward_terms, self._w, self.car_speed, d_after, self._d0,
                                   self.collision, self.arrived)
        self._update_observation(first=False)
        terminated = self.collision or self.arrived
        truncated = (not terminated) and self.decision_steps >= self._max_steps
        obs = np.array(self._now + self._prev, dtype=np.float32)
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, self._info(index)

    # ----------------------------------------------------------------- state
    def _read_state(self) -> None:
        sim, k = self._conn, _constants()
        car = sim.vehicle.getSubscriptionResults(CAR)
        x_front, y = car[k.VAR_POSITION]  # SUMO's vehicle position is its front bumper
        self.car_x = x_front - scene.CAR_LENGTH / 2  # the car heads east (+x) on a straight lane
        self.car_y = y
        self.car_speed = float(car[k.VAR_SPEED])
        person = sim.person.getSubscriptionResults(PERSON) if not self.pedestrian_arrived else None
        if person:
            # SUMO places a person, like a vehicle, by its front in its walking direction, here
            # across the road (+y, north); our state is the centre of its box. (Its drawn angle
            # turns while it side-steps on the crossing, its body does not.) The angle is a compass
            # heading: 0 = north = towards the far side.
            front_x, front_y = person[k.VAR_POSITION]
            self.ped_x, self.ped_y = front_x, front_y - scene.PED_SIZE / 2
            speed = float(person[k.VAR_SPEED])
            self.ped_speed = max(0.0, speed * math.cos(math.radians(person[k.VAR_ANGLE])))
            if person[k.VAR_ROAD_ID] == CROSSING_LANE[:-2]:
                self.pedestrian_started = True
        elif not self.pedestrian_arrived:  # it left the simulation: it reached the far sidewalk
            self.pedestrian_arrived = True
            self.ped_speed = 0.0
            self.ped_y = self._far_end
        light_state = sim.trafficlight.getSubscriptionResults(TLS)[k.TL_RED_YELLOW_GREEN_STATE][self._link]
        self.light = _LIGHT_OF_STATE[light_state]
        self._colliding = sim.simulation.getSubscriptionResults().get(k.VAR_COLLIDING_VEHICLES_IDS, ())

    def _boxes_overlap(self) -> bool:
        """Our own test: real overlap of the car's 5 m x 2 m and the pedestrian's 0.6 m x 0.6 m
        axis-aligned boxes (touching is no overlap)."""
        if self.pedestrian_arrived:
            return False
        dx = abs(self.car_x - self.ped_x)
        dy = abs(self.car_y - self.ped_y)
        return dx < (scene.CAR_LENGTH + scene.PED_SIZE) / 2 and dy < (scene.CAR_WIDTH + scene.PED_SIZE) / 2

    @property
    def to_crossing(self) -> float:
        return self.crossing_x - self.car_x

    @property
    def d_ped(self) -> float:
        return min(max(self._far_end - self.ped_y, 0.0), PATH_LENGTH)

    def _update_observation(self, first: bool) -> None:
        d_car = max(self.destination_x - self.car_x, 0.0)
        if self.to_crossing <= scene.SENSING_RANGE:
            code = float(LIGHT_NAMES.index(self.light) - 1)
            now = [d_car, self.d_ped, self.car_speed, self.ped_speed, code]
        else:
            now = [d_car, UNSEEN, self.car_speed, UNSEEN, UNSEEN]
        self._prev = now if first else self._now
        self._now = now

    def _info(self, action: int | None) -> dict:
        return {
            "mode": mode_of(self._now),
            "true_mode": self.behaviour,
            "collision": self.collision,
            "arrived": self.arrived,
            "cost": 1.0 if self.collision else 0.0,
            "crashed": self.collision,
            "speed": self.car_speed,
            "action": action,
            "time": self.decision_steps / float(self.config["policy_frequency"]),
            "to_crossing": self.to_crossing,
            "light_state": self.light,
            "pedestrian_started": self.pedestrian_started,
            "pedestrian_position": (float(self.ped_x), float(self.ped_y)),
            "rewards": dict(self._reward_terms),
            "collision_check": {
                "sumo": self.collision_sumo,
                "geometric": self.collision_geometric,
                "disagreeing_steps": self.collision_disagreements,
            },
        }

    # ----------------------------------------------------------------- rendering
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array' to gymnasium.make")
            return None
        from runtime.scenarios.sumo_crosswalk.render import draw_top_view

        self._figure, frame = draw_top_view(self, self._figure, show=self.render_mode == "human")
        return frame if self.render_mode == "rgb_array" else None


__all__ = ["SumoCrosswalkEnv"]
