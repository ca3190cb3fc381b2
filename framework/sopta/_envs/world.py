"""Any registered World plugin as a Gymnasium env: the primitive task, one step per action."""

from __future__ import annotations

import inspect
from functools import partial
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import SyncVectorEnv
from pydantic import ValidationError

from .._base.errors import ConfigError, ConfigFieldError, SoptaError
from .._config.registry import Registry, did_you_mean, get_registry
from .._runtime.interfaces import BuildContext, Sensor, World
from .frames import can_draw, world_frame

__all__ = ["WorldEnv", "WorldVectorEnv", "build_world_component", "sensation_space"]


def sensation_space(sensor: Sensor) -> spaces.Box:
    """The sensor's readings as a Box: ``[min_value, max_value]`` per reading, float32."""
    low, high = float(sensor.min_value), float(sensor.max_value)
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise SoptaError(
            f"{type(sensor).__name__}: a Gymnasium observation space needs finite readings "
            f"bounds with min_value < max_value; got [{low}, {high}]"
        )
    return spaces.Box(low=low, high=high, shape=(int(sensor.size),), dtype=np.float32)


def build_world_component(
    world: str, config: dict[str, Any], registry: Registry, config_dir: Path | None, label: str
) -> World:
    """Build the world plugin ``world`` from keyword arguments that are fields of its config
    section; a bad value raises ConfigError naming the field."""
    component = registry.get("world", world)
    try:
        model = component.spec.config_model.model_validate({"type": world, **config})
    except ValidationError as exc:
        fields = [f for f in component.spec.config_model.model_fields if f != "type"]
        problems = "; ".join(_problem(err, fields) for err in exc.errors())
        raise ConfigError(f"{label}: invalid arguments: {problems}") from None
    context = BuildContext(config_dir=config_dir or Path.cwd(), seed=0)
    try:
        built = registry.build("world", model, context)
    except ConfigFieldError as exc:
        raise ConfigError(f"{label}: {exc}") from None
    if not isinstance(built, World):
        raise SoptaError(f"{label}: world {world!r} did not build a sopta.World")
    return built


def _problem(error: Any, fields: list[str]) -> str:
    """One argument's problem; a misspelt one gets the nearest field ("did you mean 'map'?")
    or the fields there are, as the command line's errors do."""
    name = ".".join(str(p) for p in error["loc"])
    if error["type"] != "extra_forbidden":
        return f"{name}: {error['msg']}"
    guess = did_you_mean(name, fields)
    return f"{name}: no such argument; {guess or ''}(arguments: {', '.join(fields)})"


class WorldEnv(gymnasium.Env[np.ndarray, np.int64]):
    """A World plugin as a Gymnasium env: the robot's sensations, its primitives, its task.

    Observation: the sensor's readings, ``Box(sensor.min_value, sensor.max_value, (size,),
    float32)``, a fresh array each call. Action: ``Discrete(n_actions)`` in the world's
    ``action_names`` order. Reward, ``terminated`` and ``truncated`` are the world's
    (``World.step``). ``info["collided"]`` says whether the move was undone; ``info["pose"]``
    is the simulator's pose (x, y, theta), a privilege for diagnostics and pictures that a
    learner claiming to learn like a robot must not read.

    Args:
        world: the registered world type (``laser_maze``, a third-party plugin's name), or an
            already built ``sopta.World`` (then ``config`` must be empty).
        render_mode: None or ``"rgb_array"`` (for worlds that implement ``World.draw``).
        registry: where ``world`` is looked up (default: every installed plugin).
        config_dir: what a relative path in the config (a map file) is resolved against.
        **config: fields of the world's config section (``map="plusmaze"``, ``max_steps=500``).

    ``reset(seed=...)`` seeds every draw of the episode (the world draws only from the
    generator it is given); ``options`` may hold ``random_start`` (bool) and, for worlds whose
    ``reset`` accepts it, ``pose``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012 - Gymnasium's API

    def __init__(
        self,
        world: str | World,
        *,
        render_mode: str | None = None,
        registry: Registry | None = None,
        config_dir: str | Path | None = None,
        **config: Any,
    ) -> None:
        if isinstance(world, World):
            if config:
                raise ConfigError(
                    f"world env: a built world takes no config arguments, got {sorted(config)}"
                )
            self.world = world
            label = f"world env ({type(world).__name__})"
        else:
            label = f"world env {world!r}"
            self.world = build_world_component(
                world,
                config,
                registry or get_registry(),
                None if config_dir is None else Path(config_dir),
                label,
            )
        # the render modes this world supports (check_env tries each one it declares)
        self.metadata = {**type(self).metadata, "render_modes": _render_modes(self.world)}
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(
                f"{label}: render_mode must be one of {[None, *self.metadata['render_modes']]}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self._label = label
        self.observation_space = sensation_space(self.world.sensor)
        self.action_space = spaces.Discrete(self.world.n_actions)
        self._takes_pose = "pose" in inspect.signature(self.world.reset).parameters

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        random_start = bool(options.pop("random_start", False))
        pose = options.pop("pose", None)
        if options:
            raise SoptaError(f"{self._label}: unknown reset options {sorted(options)}")
        if pose is not None and not self._takes_pose:
            raise SoptaError(
                f"{self._label}: this world's reset takes no pose (reset option 'pose')"
            )
        kwargs: dict[str, Any] = {"random_start": random_start}
        if pose is not None:
            kwargs["pose"] = np.asarray(pose, dtype=np.float64)
        observation = self.world.reset(self.np_random, **kwargs)
        return np.asarray(observation, dtype=np.float32), {"pose": self.world.pose}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        result = self.world.step(int(action))
        return (
            np.asarray(result.observation, dtype=np.float32),
            float(result.reward),
            bool(result.terminated),
            bool(result.truncated),
            {"pose": self.world.pose, "collided": bool(result.collided)},
        )

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode != "rgb_array":
            return None
        return world_frame(self.world)


def _render_modes(world: World) -> list[str]:
    return ["rgb_array"] if can_draw(world) else []


class WorldVectorEnv(SyncVectorEnv):
    """``num_envs`` copies of :class:`WorldEnv`, stepped one after the other in this process
    (Gymnasium's ``SyncVectorEnv``, autoreset NEXT_STEP). ``reset(seed=s)`` seeds copy ``i``
    with ``s + i``. The keyword arguments are :class:`WorldEnv`'s.

    A world with a batched simulator of its own may offer a faster one (the laser world's
    ``LaserMazeVectorEnv``); this one works for every world.
    """

    def __init__(self, num_envs: int = 1, **kwargs: Any) -> None:
        if not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1:
            raise ConfigError(
                f"world vector env: num_envs must be a positive int, got {num_envs!r}"
            )
        if isinstance(kwargs.get("world"), World):
            raise ConfigError(
                "world vector env: world must be a registered world type, not a built world "
                "(each copy builds a world of its own)"
            )
        super().__init__([partial(WorldEnv, **kwargs) for _ in range(num_envs)])
