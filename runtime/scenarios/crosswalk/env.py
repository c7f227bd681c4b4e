"""`CrosswalkEnv` (`numerla/Crosswalk-v0`): a car, a pedestrian and a signal light on highway-env.

The scene (see `runtime.scenarios.crosswalk.scene` for the geometry): a straight two-lane road, a zebra
crossing `gap` metres (15, 25 or 35) ahead of the car's centre, a pedestrian waiting on the near
sidewalk who crosses perpendicular to the road, and a pedestrian signal light cycling
red -> green -> yellow (6 s, 5 s, 2 s by default) from a uniformly random phase. The car's
destination is 20 m past the crossing line.

Actions (10 Hz decisions): `Discrete(7)`, index i -> throttle `ACTIONS[i]`
`(0.0, 1.0, 0.5, 0.25, -1.0, -0.5, -0.25)`; a positive value is throttle (x 4 m/s^2), a negative
one brake (x 8 m/s^2), held for the 0.1 s step. The car never reverses and tops out at 20 m/s.
Its initial speed is uniform in `initial_speed` (default [6, 10] m/s).

Observation (float32, 10 values): `[d_car, d_ped, v_car, v_ped, light]` now and one step back.
`d_car` is the car's distance to its destination (0 on arrival), `d_ped` the pedestrian's
distance to the far sidewalk (10 m while waiting, more for a behaviour with a larger `kerb_offset`), `v_car`, `v_ped` their speeds, `light` 0 red, 1 yellow, 2 green.
Pedestrian and light values read -1 until the car's centre is within 15 m of the crossing line.
After reset the "one step back" half repeats the current values.

Pedestrian: the behaviour in force (`runtime.scenarios.crosswalk.behaviours`) gives the probability of
starting during each decision step from the current light; once started it walks at the
behaviour's speed to the far side, whatever the light or the car.

Mode chain (off by default): `config["mode_chain"]` is a row-stochastic matrix over
`config["behaviours"]` (default: every registered behaviour, registration order). With it the
mode follows a Markov chain: the mode in force governs the step, then the next mode is drawn
from its row. `info["true_mode"]` is always the mode in force *now*, i.e. the one that will govern
the next step (after reset: the initial `behaviour`). The mode is never in the observation.
A switch changes the start probability of a waiting pedestrian and the pace of a walking one;
the kerb it waits at (`start_side`) and how far back (`kerb_offset`) are those of the initial
behaviour.

Reward per step, with the weights in `config["reward"]`::

    r = speed * v_car / 20  -  distance * d_car / d_car(0)
        + collision * [collision]  +  arrival * [arrived]
    defaults: speed 0.1, distance 0.1, collision -10, arrival +5

(`v_car`, `d_car` after the step; `d_car(0) = gap + 20` m.) The distance term is a cost per step
of the remaining way, so waiting costs and hurrying pays; the speed term alone would sum to the
same total for every arriving episode.

Episode end: `terminated` on arrival (the car's centre reaches the destination) or a collision
(real overlap of the two boxes, checked at every simulation substep); `truncated` at
`duration` seconds (default 25 s, 250 steps). `info["cost"]` is 1.0 on a collision step
(Safety-Gymnasium / OmniSafe convention), else 0.0.

Sensor noise (off by default): `config["sensor_noise"] = {"distance": 0.3, "speed": 0.2,
"dropout": 0.05}` adds uniform noise bounded by those amplitudes (m, m/s) to the measured
`d_car`, `d_ped` and `v_car`, `v_ped` (clipped at 0: the sensors report magnitudes), and with
probability `dropout` per step loses the pedestrian track (`d_ped`, `v_ped` read -1 while the
light is seen). The observation, `info["mode"]` and everything an agent sees are the measured
values; `info["true_values"]` holds the exact ones. The noise has its own random stream (from the
reset seed), so the pedestrian and the light draw the same numbers with and without it.

`info["mode"]` holds the current values by name for a rule file's `mode` block:
`d_car`, `v_car`, `d_ped`, `v_ped` (floats, -1 unseen) and `light` ("unseen", "red", "yellow",
"green"). Derived quantities belong in the rule file as `let`s:
`to_crossing = d_car - 20` (the car centre's distance to the crossing line).

Speed: the generic highway-env machinery (`road.act`, `road.step`, the predictive collision
checks and the lane look-ups) is bypassed; `_simulate` moves only the car and the pedestrian.
The env is still a highway-env `AbstractEnv` and renders with highway-env's viewer.
"""

from __future__ import annotations

import copy
from bisect import bisect_right
from typing import Any, Mapping, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.envs.common.action import ActionType
from highway_env.envs.common.observation import ObservationType

from runtime.scenarios.crosswalk import scene
from runtime.scenarios.crosswalk.behaviours import BEHAVIOURS, LIGHTS, Behaviour, get_behaviour
from runtime.scenarios.crosswalk.reward import fill_reward_terms

ACTIONS: tuple[float, ...] = (0.0, 1.0, 0.5, 0.25, -1.0, -0.5, -0.25)
"""Action index -> throttle (positive) or brake (negative) strength, the paper's table order."""

LIGHT_NAMES: tuple[str, ...] = ("unseen", *LIGHTS)
"""`info["mode"]["light"]` values; the observation code is `LIGHT_NAMES.index(name) - 1`."""

OBS_NAMES: tuple[str, ...] = (
    "d_car", "d_ped", "v_car", "v_ped", "light",
    "d_car_prev", "d_ped_prev", "v_car_prev", "v_ped_prev", "light_prev",
)  # fmt: skip

UNSEEN = -1.0


def mode_of(now: Sequence[float]) -> dict[str, float | str]:
    """`info["mode"]`, the rules' input, from the current half of an observation (`OBS_NAMES[:5]`);
    shared by every env that emits this observation (highway-env's and SUMO's)."""
    return {"d_car": now[0], "v_car": now[2], "d_ped": now[1], "v_ped": now[3], "light": LIGHT_NAMES[int(now[4]) + 1]}


NOISE_KEYS: tuple[str, ...] = ("distance", "speed", "dropout")
GAPS: tuple[float, ...] = (15.0, 25.0, 35.0)
_OBS_HIGH_NOW = np.array([200.0, 50.0, 30.0, 20.0, 2.0], dtype=np.float32)


def _deep_merge(base: dict, delta: Mapping) -> dict:
    """Merge `delta` into `base` in place, recursing into nested dicts (highway-env's merge is shallow,
    so `{"reward": {"speed": 1}}` would otherwise drop the other reward weights)."""
    for key, value in delta.items():
        if isinstance(value, Mapping) and isinstance(base.get(key), dict):
            _deep_merge(base[key], value)
        else:
            base[key] = copy.deepcopy(value)
    return base


class ThrottleAction(ActionType):
    """The 7 discrete throttle/brake choices; the action space is built once and kept (and seeded on
    `reset(seed=...)`), so a seed set on it survives resets."""

    def __init__(self, env: "CrosswalkEnv", **kwargs: Any) -> None:
        super().__init__(env)
        self._space = spaces.Discrete(len(ACTIONS))

    def space(self) -> spaces.Discrete:
        return self._space

    @property
    def vehicle_class(self) -> type:
        return scene.CrosswalkCar

    def act(self, action: int | np.integer) -> None:
        index = int(action)
        if not 0 <= index < len(ACTIONS) or index != action:
            raise ValueError(f"action must be an integer in [0, {len(ACTIONS) - 1}], got {action!r}")
        self.controlled_vehicle.action["acceleration"] = scene.throttle_to_acceleration(ACTIONS[index])

    def get_available_actions(self) -> list[int]:
        return list(range(len(ACTIONS)))


class CrosswalkObservation(ObservationType):
    """The paper's 10 values (see the module docstring); the env keeps them up to date."""

    def __init__(self, env: "CrosswalkEnv", **kwargs: Any) -> None:
        super().__init__(env)
        high = np.concatenate([_OBS_HIGH_NOW, _OBS_HIGH_NOW])
        low = np.full(10, -1.0, dtype=np.float32)
        low[[0, 2, 5, 7]] = 0.0  # car distance and speed are never unseen
        self._space = spaces.Box(low=low, high=high, shape=(10,), dtype=np.float32)

    def space(self) -> spaces.Box:
        return self._space

    def observe(self) -> np.ndarray:
        env = self.env
        return np.array(env._now + env._prev, dtype=np.float32)


class CrosswalkEnv(AbstractEnv):
    """The paper's crosswalk task on highway-env. See the module docstring for the full contract."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    def __init__(self, config: dict | None = None, render_mode: str | None = None) -> None:
        self._now: list[float] = [0.0] * 5
        self._prev: list[float] = [0.0] * 5
        super().__init__(config, render_mode)

    # ----------------------------------------------------------------- configuration
    @classmethod
    def default_config(cls) -> dict:
        config = super().default_config()
        config.update(
            {
                "observation": {"type": "CrosswalkObservation"},
                "action": {"type": "ThrottleAction"},
                "gap": 25.0,
                "behaviour": "well_behaved",
                "behaviours": None,  # the mode chain's order; None = the registry's order
                "mode_chain": None,  # row-stochastic matrix over "behaviours", or None
                "sensor_noise": None,  # {"distance": m, "speed": m/s, "dropout": p} or None
                "initial_speed": [6.0, 10.0],  # [m/s], uniform
                "light_durations": {"red": 6.0, "green": 5.0, "yellow": 2.0},  # [s]
                "duration": 25.0,  # [s] time limit
                "reward": {"speed": 0.1, "distance": 0.1, "collision": -10.0, "arrival": 5.0},
                "policy_frequency": 10,
                "simulation_frequency": 20,
                "screen_width": 800,
                "screen_height": 180,
                "scaling": 8.0,
                "centering_position": [0.3, 0.5],
            }
        )
        return config

    def configure(self, config: dict | None) -> None:
        merged = copy.deepcopy(self.config)
        if config:
            unknown = sorted(set(config) - set(merged))
            for key in ("reward", "light_durations", "sensor_noise"):
                if isinstance(config.get(key), Mapping):
                    known = set(merged[key]) if isinstance(merged[key], Mapping) else set(NOISE_KEYS)
                    unknown += [f"{key}.{k}" for k in sorted(set(config[key]) - known)]
            if unknown:
                raise ValueError(f"unknown crosswalk config key(s): {', '.join(unknown)}")
            _deep_merge(merged, config)
        if merged["offscreen_rendering"] is None:
            merged["offscreen_rendering"] = self.render_mode != "human"
        self._validate_config(merged)  # before adopting it: a bad config leaves the env as it was
        self.config = merged

    def _validate_config(self, c: dict) -> None:
        gap = float(c["gap"])
        if not 3.0 <= gap <= scene.CROSSING_X - 3.0:
            raise ValueError(f"gap must be in [3, {scene.CROSSING_X - 3.0}] m (tasks use 15, 25, 35), got {gap}")
        self._behaviour: Behaviour = get_behaviour(str(c["behaviour"]))
        lo, hi = (float(x) for x in c["initial_speed"])
        if not 0.0 <= lo <= hi <= scene.CAR_MAX_SPEED:
            raise ValueError(f"initial_speed must be [lo, hi] with 0 <= lo <= hi <= {scene.CAR_MAX_SPEED}")
        pf, sf = int(c["policy_frequency"]), int(c["simulation_frequency"])
        if pf <= 0 or sf <= 0 or sf % pf:
            raise ValueError("simulation_frequency must be a positive multiple of policy_frequency")
        self._light_steps = {}
        for color in LIGHTS:
            steps = round(float(c["light_durations"][color]) * pf)
            if steps < 1:
                raise ValueError(f"light_durations[{color!r}] must last at least one decision step")
            self._light_steps[color] = steps
        self._noise: tuple[float, float, float] | None = None
        if c["sensor_noise"] is not None:
            n = {k: float(c["sensor_noise"].get(k, 0.0)) for k in NOISE_KEYS}
            if min(n.values()) < 0 or n["dropout"] > 1 or not all(np.isfinite(list(n.values()))):
                raise ValueError(f"sensor_noise amplitudes must be >= 0 and dropout in [0, 1], got {n}")
            self._noise = (n["distance"], n["speed"], n["dropout"])
        missing = {"speed", "distance", "collision", "arrival"} - set(c["reward"])
        if missing:
            raise ValueError(f"reward weights missing: {sorted(missing)}")
        self._chain: tuple[list[Behaviour], list[list[float]]] | None = None
        if c["mode_chain"] is not None:
            names = list(c["behaviours"]) if c["behaviours"] is not None else list(BEHAVIOURS)
            order = [get_behaviour(n) for n in names]
            matrix = np.asarray(c["mode_chain"], dtype=float)
            if matrix.shape != (len(order), len(order)):
                raise ValueError(
                    f"mode_chain must be a {len(order)}x{len(order)} matrix over behaviours {names}, "
                    f"got shape {matrix.shape}"
                )
            if (matrix < 0).any() or not np.allclose(matrix.sum(axis=1), 1.0, atol=1e-9):
                raise ValueError("mode_chain rows must be probability vectors (non-negative, summing to 1)")
            if self._behaviour.name not in names:
                raise ValueError(f"behaviour {self._behaviour.name!r} is not in the mode chain's behaviours {names}")
            cumulative = [list(np.cumsum(row)[:-1]) for row in matrix]  # bisect on these picks the column
            self._chain = (order, cumulative)

    # ----------------------------------------------------------------- spaces
    def define_spaces(self) -> None:
        # Built once: highway-env rebuilds them on every reset, which would drop a user's seed.
        if self.action_space is None:
            self.observation_type = CrosswalkObservation(self)
            self.action_type = ThrottleAction(self)
            self.observation_space = self.observation_type.space()
            self.action_space = self.action_type.space()

    # ----------------------------------------------------------------- episode
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        gym.Env.reset(self, seed=seed)
        if seed is not None:
            self.action_space.seed(seed)
            self._noise_rng = np.random.default_rng([seed, 7])  # its own stream: see the module doc
        elif not hasattr(self, "_noise_rng"):
            self._noise_rng = np.random.default_rng()
        if options and "config" in options:
            self.configure(options["config"])
        self.update_metadata()
        self.define_spaces()
        self.time = self.steps = 0
        self.done = False
        self._reset()
        obs = self.observation_type.observe()
        info = self._info(obs, None)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def _reset(self) -> None:
        rng = self.np_random
        c = self.config
        self.road = scene.build_road(rng)
        lo, hi = (float(x) for x in c["initial_speed"])
        speed = float(rng.uniform(lo, hi))
        car = scene.CrosswalkCar(self.road, [scene.CROSSING_X - float(c["gap"]), scene.EGO_LANE_Y], 0.0, speed)
        car.color = (50, 200, 0)
        self.road.vehicles.append(car)
        self.vehicle = car
        self.mode: Behaviour = self._behaviour
        self.pedestrian = scene.Pedestrian(self.road, side=self.mode.start_side, kerb_offset=self.mode.kerb_offset)
        cycle = sum(self._light_steps.values())
        self.light = scene.SignalLight(self.road, self._light_steps, phase=int(rng.integers(cycle)))
        self.zebra = scene.ZebraCrossing(self.road)
        self.road.objects.extend([self.zebra, self.pedestrian, self.light])
        self._substeps = int(c["simulation_frequency"]) // int(c["policy_frequency"])
        self._dt = 1.0 / float(c["simulation_frequency"])
        self._max_steps = int(round(float(c["duration"]) * int(c["policy_frequency"])))
        w = c["reward"]
        self._w = (float(w["speed"]), float(w["distance"]), float(w["collision"]), float(w["arrival"]))
        self._d0 = float(c["gap"]) + scene.DESTINATION_AFTER
        self.decision_steps = 0
        self.collision = False
        self.arrived = False
        self._reward_terms = {"speed": 0.0, "distance": 0.0, "collision": 0.0, "arrival": 0.0}
        self._last_reward = 0.0
        self._update_observation(first=True)

    def _simulate(self, action: int | None = None) -> None:
        car, ped, rng = self.vehicle, self.pedestrian, self.np_random
        if action is not None:
            self.action_type.act(action)
        self.light.advance()
        if not ped.started:
            # One uniform draw per waiting step, whatever the probability: the random stream then
            # does not depend on the behaviour, which keeps paired comparisons aligned.
            u = rng.random()
            if u < self.mode.start_probability(self.light.color):
                ped.start(self.mode.walking_speed)
        elif not ped.arrived:
            ped.walking_speed = self.mode.walking_speed  # a mode switch mid-crossing changes the pace
        dt = self._dt
        for _ in range(self._substeps):
            car.step(dt)
            ped.step(dt)
            self.steps += 1
            if scene.boxes_overlap(car, ped):
                self.collision = True
                break
        car.crashed = self.collision
        d_after = scene.DESTINATION_X - car.position[0]
        self.arrived = (not self.collision) and d_after <= 0.0
        self.decision_steps += 1
        if self._chain is not None:
            order, cumulative = self._chain
            row = order.index(self.mode)
            self.mode = order[bisect_right(cumulative[row], rng.random())]
        self._last_reward = fill_reward_terms(self._reward_terms, self._w, car.speed, d_after, self._d0,
                                              self.collision, self.arrived)
        self._update_observation(first=False)
        self.enable_auto_render = False

    def _update_observation(self, first: bool) -> None:
        car, ped = self.vehicle, self.pedestrian
        x = float(car.position[0])
        d_car = max(scene.DESTINATION_X - x, 0.0)
        self.to_crossing = scene.CROSSING_X - x
        if self.to_crossing <= scene.SENSING_RANGE:
            now = [d_car, float(ped.remaining), float(car.speed), float(ped.speed), float(self.light.code)]
        else:
            now = [d_car, UNSEEN, float(car.speed), UNSEEN, UNSEEN]
        self._true = now
        if self._noise is not None:
            now = self._measured(now)
        self._prev = now if first else self._now
        self._now = now

    def _measured(self, true: list[float]) -> list[float]:
        """The sensors' reading of the true values: bounded uniform noise, clipped at 0, dropouts."""
        dist, speed, dropout = self._noise  # type: ignore[misc]
        u = self._noise_rng.uniform(-1.0, 1.0, size=4)
        lost = self._noise_rng.random() < dropout  # drawn every step: the stream stays aligned
        out = list(true)
        out[0] = max(true[0] + dist * float(u[0]), 0.0)
        out[2] = max(true[2] + speed * float(u[2]), 0.0)
        if true[1] != UNSEEN:
            out[1] = UNSEEN if lost else max(true[1] + dist * float(u[1]), 0.0)
            out[3] = UNSEEN if lost else max(true[3] + speed * float(u[3]), 0.0)
        return out

    # ----------------------------------------------------------------- highway-env hooks
    def _reward(self, action: int | None) -> float:
        return self._last_reward

    def _rewards(self, action: int | None) -> dict[str, float]:
        return dict(self._reward_terms)

    def _is_terminated(self) -> bool:
        return self.collision or self.arrived

    def _is_truncated(self) -> bool:
        return self.decision_steps >= self._max_steps and not self._is_terminated()

    def _info(self, obs: np.ndarray, action: int | None = None) -> dict:
        return {
            "mode": mode_of(self._now),
            "true_mode": self.mode.name,
            "true_values": dict(zip(OBS_NAMES[:5], self._true)),
            "collision": self.collision,
            "arrived": self.arrived,
            "cost": 1.0 if self.collision else 0.0,
            "crashed": self.collision,
            "speed": self.vehicle.speed,
            "action": action,
            "time": self.decision_steps / float(self.config["policy_frequency"]),
            "to_crossing": self.to_crossing,
            "light_state": self.light.color,  # the true light, also while unseen
            "pedestrian_started": self.pedestrian.started,
            "pedestrian_position": (float(self.pedestrian.position[0]), float(self.pedestrian.position[1])),
            "rewards": dict(self._reward_terms),
        }

    # ----------------------------------------------------------------- rendering
    def render(self) -> np.ndarray | None:
        if self.render_mode is not None and self.viewer is None:
            from runtime.scenarios.crosswalk.render import CrosswalkViewer

            self.viewer = CrosswalkViewer(self)
        return super().render()


__all__ = ["ACTIONS", "CrosswalkEnv", "GAPS", "LIGHT_NAMES", "OBS_NAMES"]
