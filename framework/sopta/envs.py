"""sopta in the Gymnasium ecosystem (the optional extra ``sopta[gym]``).

Two adapters, both built through the registry, so that a third-party plugin gets them too:

- :class:`WorldEnv`: any registered World plugin as a Gymnasium env (the primitive task), and
  :class:`WorldVectorEnv`, ``num_envs`` of them;
- :class:`OptionsEnv`: one condition of an experiment config as an SMDP: observation = the
  learned state (:class:`StateObservation`: the winner or the activations), action = an option,
  reward = the option's discounted return, ``info["duration"]`` = its primitive steps.

Importing this module registers, the Gymnasium 1.x way (``gymnasium.register``; Gymnasium has
no plugin autoloading)::

    sopta-world/<name>-v0   one id per registered world plugin (sopta-world/laser_maze-v0)
    sopta/Options-v0        make("sopta/Options-v0", config="configs/sopta.yaml",
                                 condition="options", seed=0)

``gymnasium.make("sopta.envs:sopta/Options-v0", ...)`` imports it on the way. ``import sopta``
does not import Gymnasium; this module does.
"""

from __future__ import annotations

from typing import Any

import gymnasium

from ._config.registry import Registry, get_registry
from ._envs.options import (
    OBSERVATIONS,
    ActivationsObservation,
    OptionsEnv,
    StateObservation,
    WinnerObservation,
)
from ._envs.world import WorldEnv, WorldVectorEnv, sensation_space

__all__ = [
    "OBSERVATIONS",
    "OPTIONS_ENV_ID",
    "ActivationsObservation",
    "OptionsEnv",
    "StateObservation",
    "WinnerObservation",
    "WorldEnv",
    "WorldVectorEnv",
    "register_envs",
    "sensation_space",
    "world_env_id",
]

#: the id of :class:`OptionsEnv`
OPTIONS_ENV_ID = "sopta/Options-v0"


def world_env_id(world: str) -> str:
    """The Gymnasium id of the world plugin ``world``: ``sopta-world/<world>-v0``."""
    return f"sopta-world/{world}-v0"


def register_envs(registry: Registry | None = None) -> list[str]:
    """Register :data:`OPTIONS_ENV_ID` and one id per world plugin of ``registry`` (default:
    the installed plugins) with Gymnasium; return the ids registered now (idempotent)."""
    registry = registry or get_registry()
    wanted: dict[str, tuple[str, str | None, dict[str, Any]]] = {
        OPTIONS_ENV_ID: ("sopta.envs:OptionsEnv", None, {})
    }
    for name in registry.components("world"):
        wanted[world_env_id(name)] = (
            "sopta.envs:WorldEnv",
            "sopta.envs:WorldVectorEnv",
            {"world": name},
        )
    added = []
    for env_id, (entry_point, vector_entry_point, kwargs) in wanted.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point=entry_point,
            vector_entry_point=vector_entry_point,
            kwargs=kwargs,
        )
        added.append(env_id)
    return added


register_envs()
