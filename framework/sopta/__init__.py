"""sopta: agents that learn their own perceptual and temporal abstractions in continuous worlds.

This module is the public API a plugin needs: the interfaces, the records its hooks return,
the errors, the options and their context, safe state files, the registry and the episode loop.
Helpers for particular kinds of plugin live in public submodules of their own:

- :mod:`sopta.kernels`: the compiled winner search for feature learners;
- :mod:`sopta.jobs`: job and thread helpers for runners;
- :mod:`sopta.bench`: the harness for ``sopta bench`` benchmarks;
- :mod:`sopta.testing`: fakes of every interface and the conformance kit (``check_world``, ...).

Plugins import from these and never from the private ``sopta._*`` modules
(``tests/test_architecture.py`` enforces it). docs/plugins.md walks through every interface.
"""

from __future__ import annotations

import importlib
import warnings
from typing import Any

from ._base.errors import ConfigError, ConfigFieldError, PluginError, SoptaError
from ._base.inputs import checked_input, checked_samples
from ._base.state_io import atomic_write_bytes, load_state, save_state, state_int
from ._base.version import __version__
from ._config.hookspecs import hookimpl
from ._config.records import BenchmarkSpec, ComponentConfig, ComponentSpec, ConfigModel
from ._config.registry import Registry, get_registry
from ._config.safe_yaml import parse_yaml_text
from ._runtime.agent import Agent, EpisodeRecord, run_episode
from ._runtime.causal_map import CausalMap, OptionTransitions, Outcomes, StatePoses
from ._runtime.experience import RecordingWorld, TransitionRecorder
from ._runtime.interfaces import (
    BoolArray,
    BuildContext,
    ExplorationReport,
    Explorer,
    FeatureLearner,
    FloatArray,
    IntArray,
    Learner,
    PrimitiveTransitions,
    Runner,
    Sensor,
    State,
    Step,
    World,
)
from ._runtime.options import (
    ControlLaw,
    ControlLawOption,
    LearnedControlLaw,
    Option,
    OptionContext,
    PrimitiveOption,
)
from ._runtime.places import PlaceModel, ViewEpisode

__all__ = [
    "Agent",
    "BenchmarkSpec",
    "BoolArray",
    "BuildContext",
    "CausalMap",
    "ComponentConfig",
    "ComponentSpec",
    "ConfigError",
    "ConfigFieldError",
    "ConfigModel",
    "ControlLaw",
    "ControlLawOption",
    "EpisodeRecord",
    "ExplorationReport",
    "Explorer",
    "FeatureLearner",
    "FloatArray",
    "IntArray",
    "LearnedControlLaw",
    "Learner",
    "Option",
    "OptionContext",
    "OptionTransitions",
    "Outcomes",
    "PlaceModel",
    "PluginError",
    "PrimitiveOption",
    "PrimitiveTransitions",
    "RecordingWorld",
    "Registry",
    "Runner",
    "Sensor",
    "SoptaError",
    "State",
    "StatePoses",
    "Step",
    "TransitionRecorder",
    "ViewEpisode",
    "World",
    "__version__",
    "atomic_write_bytes",
    "checked_input",
    "checked_samples",
    "get_registry",
    "hookimpl",
    "load_state",
    "parse_yaml_text",
    "run_episode",
    "save_state",
    "state_int",
]

#: names that moved out of the top level: name -> (module, attribute there)
MOVED: dict[str, tuple[str, str]] = {
    **{
        name: ("sopta.kernels", name)
        for name in (
            "WINNER_NOT_FINITE",
            "WINNER_NO_UNITS",
            "WINNER_WRONG_LENGTH",
            "nearest_two",
            "nearest_unit",
            "nearest_units",
            "smallest",
            "squared_distances",
            "two_smallest",
        )
    },
    **{
        name: ("sopta.jobs", name)
        for name in ("THREAD_ENV_VARS", "JobFailure", "available_cores", "limit_threads", "run_job")
    },
    **{name: ("sopta.bench", name) for name in ("BenchRecord", "measure_rate", "ratio_record")},
    "hookspec": ("sopta._config.hookspecs", "hookspec"),
    "ENTRY_POINT_GROUP": ("sopta._config.registry", "ENTRY_POINT_GROUP"),
}


def __getattr__(name: str) -> Any:
    """The old top-level names still work, with a DeprecationWarning naming their new home."""
    if name not in MOVED:
        raise AttributeError(f"module 'sopta' has no attribute {name!r}")
    module, attribute = MOVED[name]
    home = (
        f"use {module}.{attribute}"
        if not module.startswith("sopta._")
        else "it is internal to the core; plugins do not need it"
    )
    warnings.warn(f"sopta.{name} moved: {home}", DeprecationWarning, stacklevel=2)
    return getattr(importlib.import_module(module), attribute)
