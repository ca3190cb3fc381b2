"""``sopta.compiled``: the compiled episode path's protocol, for components that opt into it.

A component opts in with a ``compiled()`` method (a control law: ``compiled(setting)``) that
returns one of the records below (numba functions plus the arrays they work on), or
:class:`NotCompiled` with the reason when its current configuration has none. When every
component of an agent has one, :func:`sopta.run_episode` runs each episode in one compiled
call with the same numbers as the Python loop; :func:`episode_path` says which path an agent
takes. docs/plugins.md ("A compiled form") states each role's functions.
"""

from __future__ import annotations

from ._runtime.compiled import (
    LOOK,
    STOP,
    V_COLLIDED,
    V_STEPS,
    V_UNIT,
    V_WINNER,
    CompiledFeatures,
    CompiledLaw,
    CompiledLearner,
    CompiledWorld,
    LawSetting,
    NotCompiled,
    episode_path,
)

__all__ = [
    "LOOK",
    "STOP",
    "V_COLLIDED",
    "V_STEPS",
    "V_UNIT",
    "V_WINNER",
    "CompiledFeatures",
    "CompiledLaw",
    "CompiledLearner",
    "CompiledWorld",
    "LawSetting",
    "NotCompiled",
    "episode_path",
]
