"""The ir-sim baseline of ``sopta bench sim``, run in a child process.

ir-sim switches matplotlib's backend and keeps global state when imported, so the benchmark
runs it in its own interpreter: ``python -m sopta_plugins.laser_maze.irsim_baseline`` reads a
JSON request on stdin (T-maze poses to scan, timing settings) and prints a JSON answer:
ir-sim's ``Lidar2D.step`` scans/s, ``EnvBase.step`` steps/s and its ranges at the poses.

The T-maze is given to ir-sim as its two solid blocks below the top corridor (polygons) and the
outer 10 m x 6 m rectangle (a closed linestring); the robot is a 0.2 m differential-drive disc
with a ``lidar2d`` of 180 beams over pi radians and 8 m range, as in the paper.
"""

from __future__ import annotations

import json
import sys
import tempfile
from importlib import metadata
from pathlib import Path

import numpy as np

import sopta
import sopta.bench

TMAZE_YAML = """
world:
  height: 6
  width: 10
  step_time: 0.1
  sample_time: 0.1
  offset: [0, 0]
  collision_mode: 'stop'
robot:
  - kinematics: {name: 'diff'}
    shape: {name: 'circle', radius: 0.2}
    state: [1.0, 5.0, 0.0]
    goal: [5.0, 0.5, 0.0]
    sensors:
      - name: 'lidar2d'
        range_min: 0
        range_max: 8
        angle_range: 3.141592653589793
        number: 180
obstacle:
  - shape: {name: 'polygon', vertices: [[0, 0], [4, 0], [4, 4], [0, 4]]}
    state: [0, 0, 0]
  - shape: {name: 'polygon', vertices: [[6, 0], [10, 0], [10, 4], [6, 4]]}
    state: [0, 0, 0]
  - shape: {name: 'linestring', vertices: [[0, 0], [10, 0], [10, 6], [0, 6], [0, 0]]}
    state: [0, 0, 0]
"""


def available() -> str | None:
    """The installed ir-sim version, or None."""
    try:
        return metadata.version("ir-sim")
    except metadata.PackageNotFoundError:
        return None


def main() -> None:
    request = json.loads(sys.stdin.read())
    poses = np.asarray(request["poses"], dtype=np.float64)
    repeats, min_time = int(request["repeats"]), float(request["min_time"])
    import io
    from contextlib import redirect_stdout

    with redirect_stdout(io.StringIO()):  # ir-sim prints its backend fallbacks
        import irsim

        with tempfile.TemporaryDirectory() as tmp:
            world_file = Path(tmp) / "tmaze.yaml"
            world_file.write_text(TMAZE_YAML, encoding="utf-8")
            env = irsim.make(str(world_file), display=False, log_level="ERROR")
    robot = env.robot
    lidar = robot.sensors[0]
    states = [pose.reshape(3, 1).copy() for pose in poses]
    ranges = []
    for state in states:
        lidar.step(state)
        ranges.append(np.asarray(lidar.get_scan()["ranges"], dtype=np.float64).tolist())
    cursor = [0]

    def scan() -> None:
        lidar.step(states[cursor[0] % len(states)])
        cursor[0] += 1

    scans = sopta.bench.measure(scan, 1, repeats=repeats, min_time=min_time)
    # env.step with the robot driving ahead/turning: ir-sim moves, checks collisions, scans
    actions = [np.array([[0.25], [0.0]]), np.array([[0.0], [np.pi / 2]])]

    def step() -> None:
        env.step(actions[cursor[0] % 2])
        cursor[0] += 1

    steps = sopta.bench.measure(step, 1, repeats=repeats, min_time=min_time)
    print(
        json.dumps(
            {
                "version": available(),
                "scans_per_s": list(scans.samples),
                "steps_per_s": list(steps.samples),
                "ranges": ranges,
                "angles": np.asarray(lidar.angle_list).tolist(),
            }
        )
    )


if __name__ == "__main__":
    main()
