"""``sopta bench sim``: the laser world's speed, with its baselines measured in the same run.

On the T-maze, at 200 random free poses (seed 0) visited in turn:

* single-robot scans/s (numba and the numpy reference) against two shapely 2 baselines: the
  naive per-ray laser (one ``LineString`` per beam, in a Python loop) and shapely's vectorised
  ufuncs on all 180 rays at once (one ``linestrings``, one ``intersection`` with the walls,
  one ``distance`` call), and against ir-sim 2.12.0's ``Lidar2D.step`` (when ir-sim is
  installed; run in a child process because importing ir-sim changes matplotlib's backend);
* ``world.step`` and ``world.peek`` per second (what the agent's hill climbing calls);
* ``gymnasium.make("sopta/TMaze-v0")`` ``env.step`` per second against ir-sim's ``env.step``;
* robot-steps/s of the vector env with 64 robots against the single env;
* scans/s for maps of 8, 100 and 1012 wall segments (T-maze, pillar halls), against the
  T-maze, and the grid against brute force on maps of 164, 196 and 1012 segments (around the
  ``pruning: auto`` threshold of 200, and far above it);
* numba's first-call time in a fresh interpreter with an empty cache (compilation) and again
  with the cache filled (what every later run pays);
* the largest range difference to shapely and to ir-sim at the benchmark poses, in metres.

Every throughput is the median of repeated samples with the slowest and fastest sample beside
it (``sopta.bench.measure``); ``sopta bench`` prints the machine's load with the table.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import shapely

import sopta.bench
from sopta.bench import BenchRecord, Rate, ratio_record

from . import irsim_baseline
from .maps import MapGeometry, load_map
from .reference import ShapelyLaser
from .sim import LaserSim
from .synthetic import pillar_hall
from .world import LaserMazeConfig, LaserMazeWorld

__all__ = ["run_sim_benchmark"]

_N_POSES = 200
_VECTOR_ROBOTS = 64

_FIRST_CALL_SCRIPT = """
import json, time
import numpy as np
from sopta_plugins.laser_maze.gym_env import LaserMazeEnv, LaserMazeVectorEnv
from sopta_plugins.laser_maze.world import LaserMazeConfig, LaserMazeWorld
start = time.perf_counter()
world = LaserMazeWorld()
world.step(0); world.peek(2); world.observe()
LaserMazeWorld(LaserMazeConfig(pruning="grid")).step(0)
env = LaserMazeEnv(); env.reset(seed=0); env.step(0)
vec = LaserMazeVectorEnv(num_envs=2); vec.reset(seed=0); vec.step(np.zeros(2, dtype=np.int64))
print(json.dumps({"first_calls_s": time.perf_counter() - start}))
"""


@dataclass(frozen=True)
class _Timing:
    """How long ``sopta.bench.measure`` samples: ``repeats`` samples of ``min_time`` s."""

    repeats: int
    min_time: float

    def rate(self, fn: Callable[[], object], items_per_call: float) -> Rate:
        return sopta.bench.measure(fn, items_per_call, repeats=self.repeats, min_time=self.min_time)


class VectorisedShapelyLaser:
    """shapely 2 on all beams at once: the honest shapely baseline.

    One ``shapely.linestrings`` call builds every ray of the scan, one ``shapely.intersection``
    meets them with the walls (prepared once), and one ``shapely.distance`` gives the distance
    from the robot to the nearest point of each intersection (NaN where a ray meets nothing:
    max_range). The same definition of a reading as :class:`ShapelyLaser`, without its Python
    loop over beams.
    """

    def __init__(self, geometry: MapGeometry, angles: np.ndarray, max_range: float) -> None:
        self.walls = geometry.free.boundary
        shapely.prepare(self.walls)
        self.angles = np.asarray(angles, dtype=np.float64)
        self.max_range = float(max_range)
        self._coords = np.empty((len(self.angles), 2, 2))

    def scan(self, x: float, y: float, theta: float) -> np.ndarray:
        bearings = theta + self.angles
        coords = self._coords
        coords[:, 0, 0] = x
        coords[:, 0, 1] = y
        coords[:, 1, 0] = x + self.max_range * np.cos(bearings)
        coords[:, 1, 1] = y + self.max_range * np.sin(bearings)
        hits = shapely.intersection(shapely.linestrings(coords), self.walls)
        distance = shapely.distance(shapely.points(x, y), hits)
        return np.where(np.isnan(distance), self.max_range, np.minimum(distance, self.max_range))


def _poses(sim: LaserSim, n: int = _N_POSES, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.array(
        [(*sim.sample_free_position(rng), rng.uniform(-math.pi, math.pi)) for _ in range(n)]
    )


def _cycling(poses: np.ndarray, fn: Callable[[float, float, float], object]) -> Callable[[], None]:
    rows = [tuple(p) for p in poses.tolist()]
    state = {"i": 0}

    def call() -> None:
        x, y, theta = rows[state["i"] % len(rows)]
        state["i"] += 1
        fn(x, y, theta)

    return call


def _scan_rate(sim: LaserSim, poses: np.ndarray, timing: _Timing) -> Rate:
    out = np.empty(sim.n_beams)
    return timing.rate(_cycling(poses, lambda x, y, t: sim.scan(x, y, t, out)), 1)


def _irsim(poses: np.ndarray, timing: _Timing) -> dict | None:
    if irsim_baseline.available() is None:
        return None
    request = json.dumps(
        {"poses": poses.tolist(), "repeats": timing.repeats, "min_time": timing.min_time}
    )
    done = subprocess.run(
        [sys.executable, "-m", "sopta_plugins.laser_maze.irsim_baseline"],
        input=request,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    if done.returncode != 0:
        tail = done.stderr.strip().splitlines()[-1:] or ["no output"]
        print(f"sim bench: ir-sim baseline failed: {tail[0]}", file=sys.stderr)
        return None
    return json.loads(done.stdout.strip().splitlines()[-1])


def _first_call_seconds() -> tuple[float, float]:
    """numba first-call time with an empty cache (compiles) and with that cache filled."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        times = []
        for _ in range(2):
            done = subprocess.run(
                [sys.executable, "-c", _FIRST_CALL_SCRIPT],
                env=env,
                capture_output=True,
                text=True,
                timeout=600,
                check=True,
            )
            times.append(float(json.loads(done.stdout.strip().splitlines()[-1])["first_calls_s"]))
    return times[0], times[1]


def _stepper(
    step: Callable[[int], tuple[bool, bool]], reset: Callable[[], object], seed: int
) -> Callable[[], None]:
    actions = np.random.default_rng(seed).integers(0, 4, 100_000).tolist()
    state = {"i": 0}

    def call() -> None:
        i = state["i"]
        state["i"] = i + 1
        terminated, truncated = step(actions[i % len(actions)])
        if terminated or truncated:
            reset()

    return call


#: the longest episode a config may ask for (LaserMazeConfig.max_steps's bound): the
#: benchmark's episodes never reach the step cap
_LONGEST = 10_000_000


def run_sim_benchmark(quick: bool) -> list[BenchRecord]:
    """The records of ``sopta bench sim`` (``quick``: short timings, no child processes)."""
    timing = _Timing(1, 0.01) if quick else _Timing(5, 0.1)
    records: list[BenchRecord] = []
    rec = records.append
    tmaze = load_map("tmaze")
    world = LaserMazeWorld(LaserMazeConfig(max_steps=_LONGEST))
    sim = world.sim
    poses = _poses(sim)
    n_check = 5 if quick else 40

    # -- single scans ------------------------------------------------------------------------
    shapely_laser = ShapelyLaser(tmaze, sim.angles, sim.max_range)
    shapely_rate = timing.rate(_cycling(poses, shapely_laser.scan), 1)
    vectorised = VectorisedShapelyLaser(tmaze, sim.angles, sim.max_range)
    vectorised_rate = timing.rate(_cycling(poses, vectorised.scan), 1)
    numba_rate = _scan_rate(sim, poses, timing)
    reference = LaserSim(tmaze, accelerate=False)
    numpy_rate = _scan_rate(reference, poses, timing)
    per_ray, all_rays = "shapely per-ray loop", "shapely vectorised (180 rays at once)"
    rec(ratio_record("scan tmaze, numba", numba_rate, "scans/s", all_rays, vectorised_rate))
    rec(
        ratio_record(
            "scan tmaze, numpy reference", numpy_rate, "scans/s", all_rays, vectorised_rate
        )
    )
    rec(ratio_record(f"scan tmaze, {all_rays}", vectorised_rate, "scans/s", per_ray, shapely_rate))
    checked = poses[:n_check].tolist()
    errors = [np.abs(sim.scan(*p) - shapely_laser.scan(*p)).max() for p in checked]
    rec(ratio_record("max |range - shapely range|", float(max(errors)), "m"))
    errors = [np.abs(vectorised.scan(*p) - shapely_laser.scan(*p)).max() for p in checked]
    rec(ratio_record("max |vectorised - per-ray shapely range|", float(max(errors)), "m"))

    # -- the world's calls -------------------------------------------------------------------
    rng = np.random.default_rng(1)
    world.reset(rng)

    def world_step(action: int) -> tuple[bool, bool]:
        result = world.step(action)
        return result.terminated, result.truncated

    step_rate = timing.rate(_stepper(world_step, lambda: world.reset(rng), 2), 1)
    actions = np.random.default_rng(3).integers(0, 4, 4096).tolist()
    peek_state = {"i": 0}

    def peek() -> None:
        peek_state["i"] += 1
        world.peek(actions[peek_state["i"] % 4096])

    peek_rate = timing.rate(peek, 1)
    rec(ratio_record("world.step tmaze", step_rate, "steps/s"))
    rec(ratio_record("world.peek tmaze", peek_rate, "peeks/s"))

    # -- Gymnasium ---------------------------------------------------------------------------
    gym_rate = vec_rate = None
    try:
        import gymnasium

        from .gym_env import register_envs
    except ImportError:
        print("sim bench: gymnasium is not installed; env rows skipped", file=sys.stderr)
    else:
        register_envs()
        env = gymnasium.make("sopta/TMaze-v0", max_steps=_LONGEST)
        env.reset(seed=0)

        def env_step(action: int) -> tuple[bool, bool]:
            _, _, terminated, truncated, _ = env.step(action)
            return terminated, truncated

        gym_rate = timing.rate(_stepper(env_step, lambda: env.reset(), 4), 1)
        vec = gymnasium.make_vec(
            "sopta/TMaze-v0", num_envs=_VECTOR_ROBOTS, vectorization_mode="vector_entry_point"
        )
        vec.reset(seed=0)
        batch_actions = np.random.default_rng(5).integers(0, 4, (256, _VECTOR_ROBOTS))
        vec_state = {"i": 0}

        def vec_step() -> None:
            vec_state["i"] += 1
            vec.step(batch_actions[vec_state["i"] % 256])

        vec_rate = timing.rate(vec_step, _VECTOR_ROBOTS)
        rec(
            ratio_record(
                f"vector env, {_VECTOR_ROBOTS} robots",
                vec_rate,
                "robot-steps/s",
                "gymnasium env.step",
                gym_rate,
            )
        )

    # -- ir-sim ------------------------------------------------------------------------------
    irsim = None if quick else _irsim(poses[:n_check], timing)
    if irsim is not None:
        label = f"ir-sim {irsim['version']}"
        rec(
            ratio_record(
                "scan tmaze, numba",
                numba_rate,
                "scans/s",
                f"{label} Lidar2D.step",
                Rate.of(irsim["scans_per_s"]),
            )
        )
        if gym_rate is not None:
            rec(
                ratio_record(
                    "gymnasium env.step tmaze",
                    gym_rate,
                    "steps/s",
                    f"{label} env.step",
                    Rate.of(irsim["steps_per_s"]),
                )
            )
        ours = np.array([sim.scan(*p) for p in poses[:n_check].tolist()])
        rec(
            ratio_record(
                "max |range - ir-sim range|",
                float(np.abs(ours - np.array(irsim["ranges"])).max()),
                "m",
            )
        )
    else:
        if not quick:
            print(
                "sim bench: ir-sim is not installed (pip install ir-sim==2.12.0); rows skipped",
                file=sys.stderr,
            )
        if gym_rate is not None:
            rec(ratio_record("gymnasium env.step tmaze", gym_rate, "steps/s"))

    # -- map size ----------------------------------------------------------------------------
    maps: list[tuple[str, MapGeometry]] = [
        ("tmaze", tmaze),
        ("pillar hall 3x4", pillar_hall(3, 4)),
        ("pillar hall 9x14", pillar_hall(9, 14)),
    ]
    base_rate = None
    for label, geometry in maps:
        map_sim = LaserSim(geometry)
        rate = _scan_rate(map_sim, _poses(map_sim), timing)
        base_rate = rate if base_rate is None else base_rate
        rec(
            ratio_record(
                f"scan {geometry.n_segments} segments ({label}, {map_sim.pruning})",
                rate,
                "scans/s",
                "scan tmaze",
                base_rate,
            )
        )
    # grid against brute force around the ``pruning: auto`` threshold and far above it
    for geometry in (pillar_hall(4, 5), pillar_hall(4, 6), maps[-1][1]):
        grid, brute = LaserSim(geometry, pruning="grid"), LaserSim(geometry, pruning="none")
        grid_poses = _poses(grid)
        rec(
            ratio_record(
                f"scan {geometry.n_segments} segments, grid",
                _scan_rate(grid, grid_poses, timing),
                "scans/s",
                "same map, no pruning",
                _scan_rate(brute, grid_poses, timing),
            )
        )

    # -- compilation -------------------------------------------------------------------------
    if not quick:
        cold, cached = _first_call_seconds()
        rec(ratio_record("numba first calls, empty cache (compile)", cold, "s"))
        rec(ratio_record("numba first calls, cache filled", cached, "s"))
    return records
