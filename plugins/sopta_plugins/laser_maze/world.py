"""The ``laser_maze`` world: a Pioneer-like disc robot with a 180-beam laser in a polygon map.

Robot and motor (the paper's Table 1): a disc of radius ``robot_radius`` at pose
(x, y, theta) in metres and radians, theta counter-clockwise from +x, kept in (-pi, pi]. Each
primitive lasts one ``dt`` = 100 ms step with no acceleration (as in Stage):

    ahead: v = +250 mm/s -> +25 mm      back:  v = -250 mm/s -> -25 mm
    left:  w = +90 deg/s -> +9 deg      right: w = -90 deg/s -> -9 deg

Each primitive has an inverse (``inverse_action``): ahead <-> back, left <-> right. A move
that did not collide is undone exactly by its inverse (to rounding: the pose is x + d cos(theta)
then x + d cos(theta) - d cos(theta)), since the pose it came from was free.

A translation that would bring the disc closer than its radius to a wall is undone (Stage's
stall) and costs ``collision_penalty`` (-5).

Motor noise and odometry (``motion_noise``): off by default, as in the paper. When on, the
motion each primitive really makes is its command with seeded Gaussian error, a standard
deviation of ``translation`` times the commanded distance and ``rotation`` times the commanded
turn (configs/sopta.yaml: 0.03 and 0.05, the magnitudes of Stage 3's default odometry error,
``odom_error [0.03 0.03 0.00 0.05]``, the paper's simulator; see docs/world.md). ``odometry``
integrates the *commands* of the primitives that did not collide, in the frame of the episode's
start, so it drifts from the truth as a wheeled robot's does. With the noise on, an inverse
undoes the nominal motion, not the noisy one.

Task (the paper's): start at the map's start pose (or a random free pose); the episode
terminates when the robot is within ``goal_radius`` (500 mm) of the goal and is truncated after
``max_steps`` (2000) steps. The reward is 0 per step, -5 per collision, plus on the last step of
the episode (terminated or truncated) the terminal reward of Eq. 1,

    r = 0.1 (d_0 - d_f),

with d_0 and d_f the Manhattan distances |x - g_x| + |y - g_y| from the start and from the
final position to the goal, in millimetres.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator
from shapely import contains_xy

import sopta

from .maps import Goal, MapGeometry, StartPose, load_map, resolve_map_path
from .sim import AUTO_GRID_MIN_SEGMENTS, LaserSim

__all__ = [
    "ACTION_NAMES",
    "INVERSE_ACTIONS",
    "LaserConfig",
    "LaserMazeConfig",
    "LaserMazeWorld",
    "LaserSensor",
    "MotionNoise",
]

#: the primitive actions in Table 1's order
ACTION_NAMES = ("ahead", "back", "left", "right")
#: the primitive that undoes each one: ahead <-> back, left <-> right
INVERSE_ACTIONS = (1, 0, 3, 2)
#: motor errors are drawn this many primitives at a time (one numpy call, not one per step)
_NOISE_BLOCK = 1024
#: the motor's generator before the first reset: the world's seed with this stream tag
_MOTION_STREAM = 0x6D6F746F72


class LaserConfig(sopta.ConfigModel):
    """The simulated SICK LMS rangefinder."""

    beams: int = Field(180, ge=1, le=4096, description="number of range readings per scan")
    fov_deg: float = Field(
        180.0,
        gt=0.0,
        le=360.0,
        description="field of view in degrees; beams run from -fov/2 to +fov/2 inclusive",
    )
    max_range: float = Field(
        8.0, gt=0.0, le=1000.0, description="maximum range in metres; misses read this"
    )
    noise_std: float = Field(
        0.0,
        ge=0.0,
        le=10.0,
        description="std of Gaussian range noise in metres on beams that hit a wall (0: exact)",
    )
    quantization: float = Field(
        0.0, ge=0.0, le=10.0, description="round ranges to multiples of this many metres (0: off)"
    )


class MotionNoise(sopta.ConfigModel):
    """Seeded Gaussian error on each primitive's motion, proportional to the command."""

    translation: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="std of the forward distance actually moved, as a share of the commanded "
        "distance (0: exact)",
    )
    rotation: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="std of the turn actually made, as a share of the commanded turn (0: exact)",
    )

    @property
    def on(self) -> bool:
        return self.translation > 0.0 or self.rotation > 0.0


class LaserMazeConfig(sopta.ComponentConfig):
    """Config of the ``laser_maze`` world (defaults: the paper's T-maze experiment)."""

    type: Literal["laser_maze"] = Field("laser_maze", description="component type")
    map: str = Field(
        "tmaze",
        description="a built-in map (tmaze, plusmaze, office) or a .yaml/.wkt map file, "
        "relative to the config file",
    )
    start: StartPose | None = Field(None, description="start pose; default: the map's")
    goal: Goal | None = Field(None, description="goal point; default: the map's")
    robot_radius: float = Field(
        0.2, gt=0.0, le=5.0, description="radius of the robot disc in metres"
    )
    linear_speed: float = Field(
        0.25, gt=0.0, le=10.0, description="speed of ahead/back in m/s (Table 1)"
    )
    angular_speed_deg: float = Field(
        90.0, gt=0.0, le=3600.0, description="turn rate of left/right in degrees/s (Table 1)"
    )
    dt: float = Field(0.1, gt=0.0, le=10.0, description="duration of one primitive step in seconds")
    max_steps: int = Field(
        2000, ge=1, le=10_000_000, description="steps after which an episode is truncated"
    )
    goal_radius: float = Field(
        0.5, gt=0.0, description="the episode terminates within this distance (m) of the goal"
    )
    collision_penalty: float = Field(
        -5.0, le=0.0, description="reward of a step whose move collided"
    )
    reward_scale: float = Field(
        0.1, ge=0.0, description="coefficient of Eq. 1, r = scale * (d0 - df), distances in mm"
    )
    random_start: bool = Field(False, description="start every episode at a random free pose")
    laser: LaserConfig = Field(default_factory=LaserConfig, description="the rangefinder")
    motion_noise: MotionNoise = Field(
        default_factory=MotionNoise,
        description="error of the motor: what each primitive really does against its command "
        "(odometry integrates the command)",
    )
    accelerate: bool = Field(
        True, description="numba kernels (true) or the numpy reference (false); same numbers"
    )
    pruning: Literal["auto", "none", "grid"] = Field(
        "auto",
        description="segment pruning for ray casting: auto (a grid from "
        f"{AUTO_GRID_MIN_SEGMENTS} walls on), none, grid",
    )
    cell_size: float | None = Field(
        None, gt=0.0, description="grid cell side in metres (default: automatic)"
    )
    coverage_cell: float = Field(
        0.25, gt=0.0, description="cell side in metres of the coverage grid"
    )

    def input_files(self, config_dir: Path) -> list[Path]:
        """The map file (a built-in map is a file of the package): its content is part of the
        experiment's identity."""
        try:
            return [resolve_map_path(self.map, config_dir)]
        except sopta.SoptaError as exc:
            raise sopta.ConfigFieldError("map", str(exc)) from None

    @model_validator(mode="after")
    def _turn_below_half_circle(self) -> LaserMazeConfig:
        if self.angular_speed_deg * self.dt >= 180.0:
            raise ValueError("angular_speed_deg * dt must be below 180 degrees per step")
        return self


class LaserSensor(sopta.Sensor):
    """The rangefinder: ``size`` ranges in metres, beam ``angles`` from -fov/2 to +fov/2.

    ``sense(pose)`` returns the exact ranges plus this sensor's own seeded noise.
    """

    def __init__(self, sim: LaserSim, config: LaserConfig, rng: np.random.Generator) -> None:
        self.sim = sim
        self.size = sim.n_beams
        self.angles = sim.angles.copy()
        self.max_value = float(config.max_range)
        self.noise_std = float(config.noise_std)
        self.quantization = float(config.quantization)
        self.noisy = self.noise_std > 0.0 or self.quantization > 0.0
        self.rng = rng

    def sense(self, pose: np.ndarray) -> np.ndarray:
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise sopta.SoptaError(f"a pose is (x, y, theta), finite; got {pose!r}")
        out = self.sim.scan(float(pose[0]), float(pose[1]), float(pose[2]))
        if self.noisy:
            self.corrupt(out, self.rng)
        return out

    def corrupt(self, ranges: np.ndarray, rng: np.random.Generator) -> None:
        """Add seeded noise to the beams that hit a wall, then quantise; in place.

        ``r' = clip(r + N(0, std), 0, max)`` for ``r < max``; then ``round(r' / q) q``,
        clipped to ``max``. Beams that hit nothing keep reading exactly ``max``.
        """
        hit = ranges < self.max_value
        if self.noise_std > 0.0:
            noisy = ranges + rng.normal(0.0, self.noise_std, ranges.shape)
            ranges[hit] = np.clip(noisy[hit], 0.0, self.max_value)
        if self.quantization > 0.0:
            q = self.quantization
            ranges[hit] = np.minimum(np.round(ranges[hit] / q) * q, self.max_value)


class LaserMazeWorld(sopta.World):
    """A robot, its laser and the paper's navigation task in one polygon map.

    Args:
        config: the world's config section.
        config_dir: directory that a relative ``map`` path is resolved against.
        seed: seeds the noise until the first ``reset``.
        geometry: use this map instead of loading ``config.map`` (benchmarks, tests).
    """

    action_names = ACTION_NAMES
    sensor: LaserSensor

    def __init__(
        self,
        config: LaserMazeConfig | None = None,
        *,
        config_dir: str | Path | None = None,
        seed: int = 0,
        geometry: MapGeometry | None = None,
    ) -> None:
        self.config = config = config if config is not None else LaserMazeConfig()
        if geometry is None:
            try:
                geometry = load_map(config.map, _as_path(config_dir))
            except sopta.SoptaError as exc:  # names the map file and line
                raise sopta.ConfigFieldError("map", str(exc)) from None
        self.geometry = g = geometry
        start, goal = self._start_and_goal(config, g)
        self.start_pose = np.array([start[0], start[1], _wrap(float(start[2]))])
        self.goal = np.asarray(goal, dtype=np.float64).copy()
        laser = config.laser
        self.sim = LaserSim(
            g,
            n_beams=laser.beams,
            fov=math.radians(laser.fov_deg),
            max_range=laser.max_range,
            robot_radius=config.robot_radius,
            pruning=config.pruning,
            accelerate=config.accelerate,
            cell_size=config.cell_size,
        )
        step = config.linear_speed * config.dt
        turn = math.radians(config.angular_speed_deg * config.dt)
        #: (forward metres, turn radians) of each primitive action, Table 1's order
        self.motion = np.array([[step, 0.0], [-step, 0.0], [0.0, turn], [0.0, -turn]])
        self._motion = tuple((float(f), float(t)) for f, t in self.motion)
        self._gx, self._gy = float(self.goal[0]), float(self.goal[1])
        self._goal_r2 = config.goal_radius**2
        self._penalty = float(config.collision_penalty)
        self._scale = float(config.reward_scale)
        self._max_steps = config.max_steps
        self._n_beams = laser.beams
        self._pose = self.start_pose.copy()
        self._peek_pose = np.empty(3)
        self._steps = 0
        self._d0 = self._manhattan_mm(float(self._pose[0]), float(self._pose[1]))
        self._done = False
        seeds = np.random.default_rng(seed).integers(0, 2**63, size=2)
        self.sensor = LaserSensor(self.sim, laser, np.random.default_rng(seeds[0]))
        self._peek_rng = np.random.default_rng(seeds[1])
        self._noisy = self.sensor.noisy
        noise = config.motion_noise
        self._motion_noisy = noise.on
        self._noise_scale = np.array([noise.translation, noise.rotation])
        self._motion_rng = np.random.default_rng((seed, _MOTION_STREAM))
        self._motion_errors = np.empty((0, 2))
        self._motion_k = 0
        self._odometry = sopta.DeadReckoning(self.motion)
        self._free_cells: tuple[np.ndarray, float, float] | None = None

    @staticmethod
    def _start_and_goal(config: LaserMazeConfig, g: MapGeometry) -> tuple[np.ndarray, np.ndarray]:
        """The task's start pose and goal, checked against the map; a bad one is reported at
        the config's key, or at the map file's line when it comes from the map."""
        start = config.start.pose if config.start is not None else g.start
        goal = np.array([config.goal.x, config.goal.y]) if config.goal is not None else g.goal
        for what, value in (("start", start), ("goal", goal)):
            if value is None:
                raise sopta.ConfigFieldError(
                    what, f"the map gives no {what} ({g.source}); set '{what}' in the world config"
                )
        assert start is not None and goal is not None
        for what, value, own in (
            ("start", start, config.start is not None),
            ("goal", goal, config.goal is not None),
        ):
            problem = g.pose_problem(float(value[0]), float(value[1]), config.robot_radius)
            if problem is not None:
                if own:
                    raise sopta.ConfigFieldError(what, f"{problem} ({g.source})")
                raise sopta.ConfigFieldError(
                    "map", f"{g.where.get(what, g.source)}: the map's {what} {problem}"
                )
        distance = float(np.hypot(start[0] - goal[0], start[1] - goal[1]))
        if distance <= config.goal_radius and not config.random_start:
            field = "start" if config.start is not None else "goal" if config.goal else "map"
            raise sopta.ConfigFieldError(
                field,
                f"the start ({float(start[0]):g}, {float(start[1]):g}) lies within goal_radius "
                f"({config.goal_radius:g} m) of the goal ({float(goal[0]):g}, {float(goal[1]):g}): "
                "every episode would end at its first step",
            )
        if not g.same_part((float(start[0]), float(start[1])), (float(goal[0]), float(goal[1]))):
            field = "goal" if config.goal is not None else "start" if config.start else "map"
            raise sopta.ConfigFieldError(
                field, f"the start and the goal are in separate parts of the map {g.source}"
            )
        return start, goal

    # -- the goal ------------------------------------------------------------------------------
    def goal_region(self) -> tuple[np.ndarray, float]:
        """The goal point and ``goal_radius``: the episode terminates within it."""
        return self.goal.copy(), float(self.config.goal_radius)

    def move_goal(self, goal: np.ndarray) -> None:
        """Move the goal to ``goal`` (x, y in metres), checked as a config's goal is: in free
        space with room for the robot, and in the start's part of the map."""
        point = np.asarray(goal, dtype=np.float64)
        if point.shape != (2,) or not np.all(np.isfinite(point)):
            raise sopta.SoptaError(
                f"laser_maze: a goal is a finite point (x, y) in metres, got {goal!r}"
            )
        x, y = float(point[0]), float(point[1])
        g = self.geometry
        problem = g.pose_problem(x, y, self.config.robot_radius)
        if problem is not None:
            raise sopta.SoptaError(f"laser_maze: the goal ({x:g}, {y:g}) {problem} ({g.source})")
        start = (float(self.start_pose[0]), float(self.start_pose[1]))
        if not g.same_part(start, (x, y)):
            raise sopta.SoptaError(
                f"laser_maze: the goal ({x:g}, {y:g}) is in another part of the map than the "
                f"start ({g.source})"
            )
        self.goal = point.copy()
        self._gx, self._gy = x, y

    # -- state -------------------------------------------------------------------------------
    @property
    def pose(self) -> np.ndarray:
        return self._pose.copy()

    @property
    def odometry(self) -> np.ndarray:
        """Dead reckoning since the episode's start (``sopta.World.odometry``)."""
        return self._odometry.pose

    @property
    def episode_steps(self) -> int:
        """Steps taken in the current episode."""
        return self._steps

    @property
    def done(self) -> bool:
        """The current episode has ended (or none is running): ``step`` needs a ``reset``."""
        return self._done

    def _manhattan_mm(self, x: float, y: float) -> float:
        return 1000.0 * (abs(x - self._gx) + abs(y - self._gy))

    def _motion_of(self, action: int) -> tuple[float, float]:
        if not 0 <= action < 4:
            raise sopta.SoptaError(
                f"laser_maze: action must be 0..3 ({', '.join(ACTION_NAMES)}); got {action!r}"
            )
        return self._motion[action]

    def _actual_motion(self, action: int) -> tuple[float, float]:
        """What primitive ``action`` really does: its command, with the motor's error when
        ``motion_noise`` is on (standard normals drawn in blocks from the episode's stream)."""
        forward, turn = self._motion_of(action)
        if not self._motion_noisy:
            return forward, turn
        k = self._motion_k
        if k == len(self._motion_errors):
            self._motion_errors = self._motion_rng.standard_normal((_NOISE_BLOCK, 2))
            self._motion_errors *= self._noise_scale
            k = 0
        e_forward, e_turn = self._motion_errors[k].tolist()
        self._motion_k = k + 1
        return forward * (1.0 + e_forward), turn * (1.0 + e_turn)

    def inverse_action(self, action: int) -> int:
        """ahead <-> back, left <-> right (:data:`INVERSE_ACTIONS`)."""
        self._motion_of(action)  # validates
        return INVERSE_ACTIONS[action]

    # -- episodes ----------------------------------------------------------------------------
    def reset(
        self,
        rng: np.random.Generator,
        *,
        random_start: bool = False,
        pose: np.ndarray | None = None,
    ) -> np.ndarray:
        """Start an episode and return the first observation.

        The start is ``pose`` when given, else a random free pose at least ``goal_radius``
        from the goal when ``random_start`` (or the config's ``random_start``) is set, else the
        map's start pose. ``rng`` also seeds the laser noise of the episode.
        """
        if pose is not None:
            self._pose = self._checked_pose(pose)
        elif random_start or self.config.random_start:
            self._pose = self._random_start(rng)
        else:
            self._pose = self.start_pose.copy()
        seeds = rng.integers(0, 2**63, size=2)
        self.sensor.rng = np.random.default_rng(seeds[0])
        self._peek_rng = np.random.default_rng(seeds[1])
        if self._motion_noisy:
            # drawn only when the motor is noisy, so that a noise-free world's episodes (the
            # paper's config) consume the caller's generator exactly as before
            self._restart_motion_noise(int(rng.integers(0, 2**63)))
        self._odometry.reset()
        self._steps = 0
        self._d0 = self._manhattan_mm(float(self._pose[0]), float(self._pose[1]))
        self._done = False
        return self.observe()

    def _restart_motion_noise(self, seed: int) -> None:
        self._motion_rng = np.random.default_rng(seed)
        self._motion_errors = np.empty((0, 2))
        self._motion_k = 0

    def _random_start(self, rng: np.random.Generator) -> np.ndarray:
        for _ in range(10_000):
            pose = self.sample_free_pose(rng)
            if (pose[0] - self._gx) ** 2 + (pose[1] - self._gy) ** 2 > self._goal_r2:
                return pose
        raise sopta.SoptaError(f"{self.geometry.source}: no free start pose away from the goal")

    def step(self, action: int) -> sopta.Step:
        """One primitive action of the task: move, sense, reward (Eq. 1 on the last step)."""
        obs = np.empty(self._n_beams)
        reward, terminated, truncated, collided = self.advance(action, obs)
        return sopta.Step(obs, reward, terminated, truncated, collided)

    def advance(self, action: int, out: np.ndarray) -> tuple[float, bool, bool, bool]:
        """``step`` without the Step record: the observation goes into ``out`` (float64 or
        float32, shape (beams,)); returns (reward, terminated, truncated, collided)."""
        if self._done:
            raise sopta.SoptaError("laser_maze: the episode is over; call reset() first")
        if self._motion_noisy:
            forward, turn = self._actual_motion(action)
        else:
            forward, turn = self._motion_of(action)
        collided = self.sim.move_scan(self._pose, self._pose, forward, turn, out)
        if not collided:
            self._odometry.add(action)
        if self._noisy:
            self.sensor.corrupt(out, self.sensor.rng)
        reward, terminated, truncated = self._task()
        if collided:
            reward += self._penalty
        return reward, terminated, truncated, collided

    def _task(self) -> tuple[float, bool, bool]:
        """Count the step and return (terminal reward or 0, terminated, truncated)."""
        self._steps += 1
        x, y, _ = self._pose.tolist()
        dx = x - self._gx
        dy = y - self._gy
        terminated = dx * dx + dy * dy <= self._goal_r2
        truncated = not terminated and self._steps >= self._max_steps
        if terminated or truncated:
            self._done = True
            return self._scale * (self._d0 - 1000.0 * (abs(dx) + abs(dy))), terminated, truncated
        return 0.0, terminated, truncated

    # -- motor and sensor outside the task ---------------------------------------------------
    def move(self, action: int) -> tuple[np.ndarray, bool]:
        forward, turn = self._actual_motion(action)
        obs = np.empty(self._n_beams)
        collided = self.sim.move_scan(self._pose, self._pose, forward, turn, obs)
        if not collided:
            self._odometry.add(action)
        if self._noisy:
            self.sensor.corrupt(obs, self.sensor.rng)
        return obs, collided

    def peek(self, action: int) -> np.ndarray:
        """The observation ``action`` would produce; nothing changes (noise, if any, comes
        from a separate generator so that peeking never alters the episode's own noise). The
        motion is the nominal one: a look ahead knows the command, not the motor's error."""
        forward, turn = self._motion_of(action)
        obs = np.empty(self._n_beams)
        self.sim.move_scan(self._pose, self._peek_pose, forward, turn, obs)
        if self._noisy:
            self.sensor.corrupt(obs, self._peek_rng)
        return obs

    def observe(self) -> np.ndarray:
        """A fresh reading at the current pose."""
        obs = np.empty(self._n_beams)
        x, y, theta = self._pose.tolist()
        self.sim.scan(x, y, theta, obs)
        if self._noisy:
            self.sensor.corrupt(obs, self.sensor.rng)
        return obs

    def place(self, pose: np.ndarray) -> np.ndarray:
        """Put the robot at a free ``pose`` and return the observation there. This ends any
        running episode (``step`` then needs ``reset``; ``move`` and ``peek`` work)."""
        self._pose = self._checked_pose(pose)
        self._done = True
        self._odometry.reset()  # a teleport: the robot's own frame starts here
        return self.observe()

    def _checked_pose(self, pose: np.ndarray) -> np.ndarray:
        values = np.asarray(pose, dtype=np.float64).reshape(-1)
        if values.shape != (3,) or not np.all(np.isfinite(values)):
            raise sopta.SoptaError(f"laser_maze: a pose is (x, y, theta), finite; got {pose!r}")
        x, y, theta = values.tolist()
        if not self.sim.is_free(x, y):
            raise sopta.SoptaError(
                f"laser_maze: pose ({x:g}, {y:g}) is not free in {self.geometry.name}: the robot "
                f"(radius {self.config.robot_radius:g} m) must be inside the map and clear of walls"
            )
        return np.array([x, y, _wrap(theta)])

    def sample_free_pose(self, rng: np.random.Generator) -> np.ndarray:
        """A uniformly random pose where the robot fits; heading uniform in [-pi, pi)."""
        x, y = self.sim.sample_free_position(rng)
        return np.array([x, y, _wrap(float(rng.uniform(-math.pi, math.pi)))])

    # -- measures and pictures ---------------------------------------------------------------
    def coverage(self, positions: np.ndarray) -> float:
        """Share of the coverage grid's reachable cells (cells whose centre the robot's centre
        can occupy) that contain at least one of ``positions`` (n, 2 or more)."""
        points = np.asarray(positions, dtype=np.float64)
        if points.size == 0:
            return 0.0
        if points.ndim != 2 or points.shape[1] < 2:
            raise sopta.SoptaError(
                f"coverage: positions must have shape (n, 2); got {points.shape}"
            )
        free, x0, y0 = self._reachable_cells()
        h = self.config.coverage_cell
        i = np.floor((points[:, 0] - x0) / h).astype(np.int64)
        j = np.floor((points[:, 1] - y0) / h).astype(np.int64)
        ny, nx = free.shape
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        visited = np.zeros_like(free)
        visited[j[inside], i[inside]] = True
        reachable = int(np.count_nonzero(free))
        return float(np.count_nonzero(visited & free)) / max(1, reachable)

    def _reachable_cells(self) -> tuple[np.ndarray, float, float]:
        if self._free_cells is None:
            h = self.config.coverage_cell
            xmin, ymin, xmax, ymax = self.geometry.bounds
            nx = max(1, math.ceil((xmax - xmin) / h))
            ny = max(1, math.ceil((ymax - ymin) / h))
            cx = xmin + (np.arange(nx) + 0.5) * h
            cy = ymin + (np.arange(ny) + 0.5) * h
            gx, gy = np.meshgrid(cx, cy)
            reachable = self.geometry.free.buffer(-self.config.robot_radius)
            self._free_cells = (contains_xy(reachable, gx, gy), xmin, ymin)
        return self._free_cells

    def render(
        self,
        path: str | Path,
        *,
        trajectory: np.ndarray | None = None,
        markers: np.ndarray | None = None,
        scan_pose: np.ndarray | None = None,
        title: str | None = None,
    ) -> None:
        """Draw the map, start, goal, a trajectory, option-start markers and a scan to PNG."""
        from .render import render_world

        render_world(
            self, path, trajectory=trajectory, markers=markers, scan_pose=scan_pose, title=title
        )

    def draw(self, ax: Any) -> None:
        """Draw the map (free space, walls, start, goal) into a matplotlib ``Axes``."""
        from .render import draw_map

        draw_map(ax, self)


def _wrap(theta: float) -> float:
    """An angle in (-pi, pi]."""
    wrapped = math.remainder(theta, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def _as_path(config_dir: str | Path | None) -> Path | None:
    return None if config_dir is None else Path(config_dir)
