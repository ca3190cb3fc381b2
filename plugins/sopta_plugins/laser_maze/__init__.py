"""Built-in sopta plugin ``laser_maze``: a 2D laser-rangefinder robot world (Stage replacement).

Provides the world kind ``laser_maze`` (:class:`LaserMazeWorld`), the benchmark ``sim``, and,
when Gymnasium is installed, the Gymnasium ids of :data:`gym_env.ENV_IDS`, registered when this
module is imported (``import sopta_plugins.laser_maze`` before ``gymnasium.make``, or
``gymnasium.make("sopta_plugins.laser_maze:sopta/TMaze-v0")``).
"""

from __future__ import annotations

import sopta

from .maps import MapGeometry, builtin_maps, load_map
from .world import LaserConfig, LaserMazeConfig, LaserMazeWorld, LaserSensor

__all__ = [
    "LaserConfig",
    "LaserMazeConfig",
    "LaserMazeWorld",
    "LaserSensor",
    "MapGeometry",
    "builtin_maps",
    "load_map",
]


def _build_world(config: LaserMazeConfig, ctx: sopta.BuildContext) -> LaserMazeWorld:
    return LaserMazeWorld(config, config_dir=ctx.config_dir, seed=ctx.seed)


@sopta.hookimpl
def sopta_worlds() -> list[sopta.ComponentSpec]:
    return [
        sopta.ComponentSpec(
            name="laser_maze",
            factory=_build_world,
            config_model=LaserMazeConfig,
            description="disc robot with a 180-beam laser in polygon maps (the T-maze, ...)",
        )
    ]


@sopta.hookimpl
def sopta_benchmarks() -> list[sopta.BenchmarkSpec]:
    from .bench import run_sim_benchmark

    return [
        sopta.BenchmarkSpec(
            name="sim",
            run=run_sim_benchmark,
            description="laser world: scans/s, env steps/s, batched steps/s vs shapely and ir-sim",
        )
    ]


def _register_gymnasium() -> None:
    try:
        import gymnasium  # noqa: F401 - optional dependency (extra "gym")
    except ImportError:
        return
    from .gym_env import register_envs

    register_envs()


_register_gymnasium()
