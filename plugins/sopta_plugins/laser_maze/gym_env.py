"""Gymnasium environments of the laser world: one robot, and many robots stepped in one call.

``import sopta_plugins.laser_maze`` registers (Gymnasium 1.x has no plugin autoloading)::

    sopta/TMaze-v0  sopta/PlusMaze-v0  sopta/Office-v0   one built-in map each
    sopta/LaserMaze-v0                                    any map: make(..., map="my.yaml")

Every id also has a vector entry point, so ``gymnasium.make_vec(id, num_envs=64,
vectorization_mode="vector_entry_point")`` builds :class:`LaserMazeVectorEnv`. Keyword
arguments of ``make`` are fields of the ``laser_maze`` world config (``max_steps=500``,
``laser={"noise_std": 0.01}``, ``random_start=True``, ...).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from pydantic import ValidationError

import sopta

from .world import LaserMazeConfig, LaserMazeWorld

__all__ = ["ENV_IDS", "LaserMazeEnv", "LaserMazeVectorEnv", "register_envs"]

#: Gymnasium id -> built-in map (None: the map is a keyword, default tmaze)
ENV_IDS: dict[str, str | None] = {
    "sopta/TMaze-v0": "tmaze",
    "sopta/PlusMaze-v0": "plusmaze",
    "sopta/Office-v0": "office",
    "sopta/LaserMaze-v0": None,
}


def _config(map: str, kwargs: dict[str, Any]) -> LaserMazeConfig:
    try:
        return LaserMazeConfig(map=map, **kwargs)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in err['loc'])}: {err['msg']}" for err in exc.errors()
        )
        raise sopta.ConfigError(f"laser_maze env: invalid arguments: {problems}") from None


class LaserMazeEnv(gymnasium.Env[np.ndarray, np.int64]):
    """One robot in a laser-maze world, as a Gymnasium env.

    Observation: ``Box(0, max_range, (beams,), float32)``, a fresh array each call, ranges in
    metres from the rightmost beam (-90 deg) to the leftmost (+90 deg). Action: ``Discrete(4)``
    in Table 1's order (0 ahead, 1 back, 2 left, 3 right). Reward, termination and
    truncation are the world's (Eq. 1 on the last step). ``info["pose"]`` is (x, y, theta)
    after the step (the simulator's: a privilege, for diagnostics), ``info["odometry"]`` the
    robot's own dead-reckoned (x, y, theta) since the reset and ``info["collided"]`` whether
    the move was undone.

    ``reset(seed=...)`` seeds everything (random starts and noise); ``options`` may hold
    ``random_start`` (bool) or ``pose`` (x, y, theta).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012 - Gymnasium's API

    def __init__(self, map: str = "tmaze", render_mode: str | None = None, **config: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise sopta.ConfigError(
                f"laser_maze env: render_mode must be None or 'rgb_array', got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.world = LaserMazeWorld(_config(map, config))
        beams = self.world.config.laser.beams
        self._beams = beams
        self.observation_space = spaces.Box(
            low=0.0, high=self.world.config.laser.max_range, shape=(beams,), dtype=np.float32
        )
        self.action_space = spaces.Discrete(4)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"random_start", "pose"}
        if unknown:
            raise sopta.SoptaError(f"laser_maze env: unknown reset options {sorted(unknown)}")
        observation = self.world.reset(
            self.np_random,
            random_start=bool(options.get("random_start", False)),
            pose=options.get("pose"),
        )
        return observation.astype(np.float32), {
            "pose": self.world.pose,
            "odometry": self.world.odometry,
        }

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs = np.empty(self._beams, dtype=np.float32)
        reward, terminated, truncated, collided = self.world.advance(int(action), obs)
        info = {"pose": self.world.pose, "odometry": self.world.odometry, "collided": collided}
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode != "rgb_array":
            return None
        from .render import render_rgb

        return render_rgb(self.world, scan_pose=self.world.pose)


class LaserMazeVectorEnv(VectorEnv):
    """``num_envs`` robots in one map, all stepped (motion, collision, 180-beam scans) by one
    compiled call.

    Spaces: ``single_observation_space`` is the single env's Box, ``observation_space`` its
    batch (num_envs, beams); ``action_space`` is ``MultiDiscrete([4] * num_envs)``.
    Autoreset is Gymnasium's NEXT_STEP: a robot whose episode ended is reset by the next
    ``step`` (its action is ignored; it returns the first observation with reward 0).
    ``infos`` holds ``pose`` (num_envs, 3) and ``collided`` (num_envs,). One generator, seeded by
    ``reset(seed=...)``, drives every random start and the noise. ``reset(options=...)`` takes
    ``random_start`` and ``reset_mask`` (bool array: reset only those robots).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}  # noqa: RUF012

    def __init__(self, num_envs: int = 64, map: str = "tmaze", **config: Any) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise sopta.ConfigError(
                f"laser_maze vector env: num_envs must be a positive int, got {num_envs!r}"
            )
        self.num_envs = num_envs
        self.world = world = LaserMazeWorld(_config(map, config))
        self.render_mode = None
        cfg = world.config
        if cfg.motion_noise.on:
            # one compiled call moves every robot by the same table of motions
            raise sopta.ConfigError(
                "laser_maze vector env: motion_noise is not supported (every robot moves by "
                "the nominal table in one compiled call); use gymnasium.make_vec with "
                "vectorization_mode='sync' over the single env instead"
            )
        self._beams = cfg.laser.beams
        self.single_observation_space = spaces.Box(
            0.0, cfg.laser.max_range, (self._beams,), np.float32
        )
        self.single_action_space = spaces.Discrete(4)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = spaces.MultiDiscrete(np.full(num_envs, 4))
        #: Table 1's four primitives and a fifth, no-op row used to re-scan reset robots
        self._motion = np.ascontiguousarray(np.vstack([world.motion, [[0.0, 0.0]]]))
        self._poses = np.tile(world.start_pose, (num_envs, 1))
        self._steps = np.zeros(num_envs, dtype=np.int64)
        self._d0 = np.zeros(num_envs)
        self._pending_reset = np.zeros(num_envs, dtype=bool)
        self._random_start = cfg.random_start
        self._goal = world.goal
        self._goal_r2 = cfg.goal_radius**2
        self._collided = np.zeros(num_envs, dtype=bool)
        self._live = np.ones(num_envs, dtype=bool)
        self._task = np.array(
            [
                world.goal[0],
                world.goal[1],
                cfg.goal_radius**2,
                float(cfg.max_steps),
                cfg.collision_penalty,
                cfg.reward_scale,
            ]
        )

    def _start(self, robots: np.ndarray, random_start: bool) -> None:
        rng = self.np_random
        for r in np.flatnonzero(robots):
            if random_start:
                self._poses[r] = self.world._random_start(rng)
            else:
                self._poses[r] = self.world.start_pose
        self._steps[robots] = 0
        self._d0[robots] = 1000.0 * np.abs(self._poses[robots, :2] - self._goal).sum(axis=1)
        self._pending_reset[robots] = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        random_start = bool(options.pop("random_start", self._random_start))
        if options:
            raise sopta.SoptaError(
                f"laser_maze vector env: unknown reset options {sorted(options)}"
            )
        robots = (
            np.ones(self.num_envs, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        )
        if robots.shape != (self.num_envs,):
            raise sopta.SoptaError(
                f"laser_maze vector env: reset_mask must have shape ({self.num_envs},)"
            )
        self._start(robots, random_start)
        obs = np.empty((self.num_envs, self._beams), dtype=np.float32)
        noop = np.full(self.num_envs, 4, dtype=np.int64)
        self.world.sim.batch_step(self._poses, noop, self._motion, obs, self._collided)
        self._corrupt(obs)
        return obs, {"pose": self._poses.copy()}

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        acts = np.asarray(actions)
        if acts.shape != (self.num_envs,) or acts.dtype.kind not in "iu":
            raise sopta.SoptaError(
                f"laser_maze vector env: actions must be {self.num_envs} integers, got shape "
                f"{acts.shape} dtype {acts.dtype}"
            )
        acts = acts.astype(np.int64, copy=False)
        n = self.num_envs
        live = self._live
        if self._pending_reset.any():
            # check before resetting anyone, so that a bad call changes nothing
            self._check_actions(acts, ~self._pending_reset)
            live = ~self._pending_reset
            self._start(self._pending_reset, self._random_start)
        obs = np.empty((n, self._beams), dtype=np.float32)
        collided = np.empty(n, dtype=bool)
        rewards = np.empty(n)
        terminated = np.empty(n, dtype=bool)
        truncated = np.empty(n, dtype=bool)
        bad = self.world.sim.batch_task_step(
            self._poses,
            acts,
            live,
            self._steps,
            self._d0,
            self._task,
            self._motion,
            obs,
            collided,
            rewards,
            terminated,
            truncated,
        )
        if bad >= 0:
            self._check_actions(acts, live)
        self._corrupt(obs)
        self._pending_reset = terminated | truncated
        return (
            obs,
            rewards,
            terminated,
            truncated,
            {"pose": self._poses.copy(), "collided": collided},
        )

    @staticmethod
    def _check_actions(actions: np.ndarray, live: np.ndarray) -> None:
        used = actions[live]
        if used.size and (used.min() < 0 or used.max() > 3):
            raise sopta.SoptaError(
                "laser_maze vector env: actions must be 0..3 (ahead, back, left, right)"
            )

    def _corrupt(self, obs: np.ndarray) -> None:
        sensor = self.world.sensor
        if sensor.noisy:
            for row in obs:
                sensor.corrupt(row, self.np_random)


def register_envs() -> None:
    """Register the ids of :data:`ENV_IDS` with Gymnasium (idempotent)."""
    for env_id, map_name in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="sopta_plugins.laser_maze.gym_env:LaserMazeEnv",
            vector_entry_point="sopta_plugins.laser_maze.gym_env:LaserMazeVectorEnv",
            kwargs={} if map_name is None else {"map": map_name},
        )
