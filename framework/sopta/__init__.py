"""sopta: agents that learn their own perceptual and temporal abstractions in continuous worlds.

This module is the public API a plugin needs: the interfaces, the records its hooks return,
the errors, the options and their context, safe state files, the registry and the episode loop.
Helpers for particular kinds of plugin live in public submodules of their own:

- :mod:`sopta.kernels`: the compiled winner search for feature learners;
- :mod:`sopta.compiled`: the protocol of the compiled episode path a component opts into;
- :mod:`sopta.jobs`: job and thread helpers for runners;
- :mod:`sopta.bench`: the harness for ``sopta bench`` benchmarks;
- :mod:`sopta.figures`: figure titles that wrap instead of being cut off;
- :mod:`sopta.testing`: fakes of every interface and the conformance kit (``check_world``, ...);
- :mod:`sopta.tracking`: the interface of trackers (TensorBoard, MLflow) and what they receive.

Each name is documented once, in docs/plugins.md ("The public API"). A name that left the top
level raises an AttributeError that says where it lives now (a 0.x release keeps no aliases).

Plugins import from these and never from the private ``sopta._*`` modules
(``tests/test_architecture.py`` enforces it). docs/plugins.md walks through every interface.
"""

from __future__ import annotations

import importlib

from ._base.errors import ConfigError, ConfigFieldError, PluginError, SoptaError
from ._base.inputs import checked_input, checked_samples
from ._base.state_io import arrays_like, atomic_write_bytes, load_state, save_state, state_int
from ._base.version import __version__
from ._config.hookspecs import hookimpl
from ._config.records import BenchmarkSpec, ComponentConfig, ComponentSpec, ConfigModel
from ._config.registry import Registry, get_registry
from ._config.safe_yaml import parse_yaml_text
from ._runtime.agent import Agent, EpisodeRecord, run_episode
from ._runtime.causal_map import CausalMap, OptionTransitions, Outcomes, StatePoses
from ._runtime.experience import TransitionRecorder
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
from ._runtime.odometry import DeadReckoning, integrate_motions
from ._runtime.option_model import OptionModel
from ._runtime.options import (
    ControlLaw,
    ControlLawOption,
    InitiationRule,
    LearnedControlLaw,
    Option,
    OptionContext,
    PrimitiveOption,
    RepeatLimit,
    SelfLoopBlocker,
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
    "DeadReckoning",
    "EpisodeRecord",
    "ExplorationReport",
    "Explorer",
    "FeatureLearner",
    "FloatArray",
    "InitiationRule",
    "IntArray",
    "LearnedControlLaw",
    "Learner",
    "Option",
    "OptionContext",
    "OptionModel",
    "OptionTransitions",
    "Outcomes",
    "PlaceModel",
    "PluginError",
    "PrimitiveOption",
    "PrimitiveTransitions",
    "Registry",
    "RepeatLimit",
    "Runner",
    "SelfLoopBlocker",
    "Sensor",
    "SoptaError",
    "State",
    "StatePoses",
    "Step",
    "TransitionRecorder",
    "ViewEpisode",
    "World",
    "__version__",
    "arrays_like",
    "atomic_write_bytes",
    "checked_input",
    "checked_samples",
    "get_registry",
    "hookimpl",
    "integrate_motions",
    "load_state",
    "parse_yaml_text",
    "run_episode",
    "save_state",
    "state_int",
]

#: names that left the top level: name -> where it lives now (an AttributeError says so)
MOVED: dict[str, str] = {
    **{
        name: f"sopta.kernels.{name}"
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
        name: f"sopta.jobs.{name}"
        for name in ("THREAD_ENV_VARS", "JobFailure", "available_cores", "limit_threads", "run_job")
    },
    **{name: f"sopta.bench.{name}" for name in ("BenchRecord", "measure_rate", "ratio_record")},
    "RecordingWorld": "the core (it records the exploration walk; plugins do not need it)",
    "hookspec": "the core (plugins implement hooks with sopta.hookimpl)",
    "ENTRY_POINT_GROUP": 'the core (the entry-point group is "sopta.plugins")',
}


#: the public submodules, imported on first use (``sopta.testing`` works without an import of
#: its own; ``sopta.envs`` imports Gymnasium only then)
SUBMODULES = ("bench", "compiled", "envs", "figures", "jobs", "kernels", "testing", "tracking")


def __getattr__(name: str) -> object:
    """A public submodule, imported on first use; a name that left the top level: say where
    it lives now."""
    if name in SUBMODULES:
        return importlib.import_module(f"sopta.{name}")
    if name in MOVED:
        raise AttributeError(
            f"sopta.{name} is no longer public at the top level: see {MOVED[name]}"
        )
    raise AttributeError(f"module 'sopta' has no attribute {name!r}")
