"""A Gymnasium environment around the 2WD simulator, for other agents (RL, hand-written, ...).

``Nav2WDEnv(task="oa" | "lf" | "oalf", arena="evolve" | "test" | <file>)`` is a
:class:`gymnasium.Env` over the same physics functions the GA uses
(:mod:`.physics`), so an episode equals one start of the fitness evaluation:

* observation: the task's sensor readings in [0, 1] (OA the six IR beams, LF the
  two light sensors, OA-LF both: 6 / 2 / 8 floats), noise included;
* action: the two wheel speeds (left, right) as fractions of max_rpm in [-1, 1];
* reward: the change of the start's fitness (eq. 4.52 / 4.58) over the step, so
  the rewards of an episode add up to its final fitness minus the fitness at
  reset; ``info`` carries the fitness and its terms;
* terminated: crashed, left the arena or reached the light; truncated: the
  arena's duration is over.

``reset(seed=..., options={"start": i, "noise": array [T, 8]})``: the start
(default: drawn from the env's seeded generator) and optionally a fixed noise sequence (default:
drawn from the env's seeded generator, uniform in +-level per reading).
Registered as ``vpld-hw/Nav2WD-v0``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .arena import task_arena
from .config import load_config
from .controllers import SENSORS
from .physics import (
    NA,
    NS,
    NT,
    RUNNING,
    TERMS,
    advance,
    ir_dirs,
    params,
    sense,
    start_episode,
    terms,
)

__all__ = ["ENV_ID", "Nav2WDEnv"]

ENV_ID = "vpld-hw/Nav2WD-v0"


class Nav2WDEnv(gym.Env):
    metadata = {"render_modes": []}  # noqa: RUF012 - gymnasium.Env declares it so

    def __init__(self, task: str = "oa", arena: str = "evolve", config: str | None = None) -> None:
        self.cfg = load_config(config)
        self.arena = task_arena(self.cfg, task, arena)
        self.task = task
        self._sensors = np.array(SENSORS[task], dtype=np.int64)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(len(self._sensors),), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._par = params(self.cfg, self.arena)
        self._dirs = ir_dirs(self.cfg)
        self._boxes = np.ascontiguousarray(self.arena.boxes)
        self._near = np.zeros(self._boxes.shape[0], dtype=np.bool_)
        self._st = np.zeros(NS)
        self._acc = np.zeros(NA)
        self._vis = np.zeros(self.arena.explorable.shape, dtype=np.bool_)
        self._r = np.zeros(8)
        self._terms = np.zeros(NT)
        self._t = 0
        self._noise: np.ndarray | None = None

    def _observe(self) -> np.ndarray:
        noise = self._noise[self._t] if self._noise is not None else \
            self.np_random.uniform(-self.cfg.noise_level, self.cfg.noise_level, 8)
        self._sees = sense(self._st, self._par, self._dirs, self._boxes, self._near, np.ascontiguousarray(noise),
                           self._r)
        return self._r[self._sensors].copy()

    def _info(self) -> dict:
        terms(self._acc, self._par, self._terms)
        names = TERMS[self.task]
        return {"fitness": float(self._terms[0]), "terms": {n: float(self._terms[i]) for i, n in enumerate(names)},
                "start": self._start, "step": self._t, "pose": self._st[:3].copy(), "status": int(self._st[3])}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        S = self.arena.n_starts
        i = options.get("start")
        if i is None:
            i = int(self.np_random.integers(S))
        if not isinstance(i, (int, np.integer)) or not 0 <= i < S:
            raise ValueError(f"options['start'] = {i!r}: expected 0 .. {S - 1}")
        self._start = int(i)
        noise = options.get("noise")
        if noise is not None:
            noise = np.asarray(noise, dtype=np.float64)
            if noise.shape != (self.arena.steps, 8):
                raise ValueError(f"options['noise'].shape = {noise.shape}: expected ({self.arena.steps}, 8)")
        self._noise = noise
        self._t = 0
        start_episode(np.ascontiguousarray(self.arena.starts[self._start]), self._par, self.arena.explorable, self._st,
                      self._acc, self._vis)
        obs = self._observe()
        info = self._info()
        self._fitness = info["fitness"]
        return obs, info

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0)
        m = self.cfg.max_rpm
        advance(self._st, self._acc, m * a[0], m * a[1], self._sees, self._par, self._boxes, self.arena.explorable,
                self._vis)
        self._t += 1
        terminated = self._st[3] != RUNNING
        truncated = not terminated and self._t >= self.arena.steps
        obs = self._observe() if not (terminated or truncated) else self._r[self._sensors].copy()
        info = self._info()
        reward = info["fitness"] - self._fitness
        self._fitness = info["fitness"]
        return obs, float(reward), bool(terminated), bool(truncated), info


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point=f"{__name__}:Nav2WDEnv")
