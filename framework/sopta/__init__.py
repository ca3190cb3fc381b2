"""sopta: agents that learn their own perceptual and temporal abstractions in continuous worlds.

This module is the public API. Plugins import from here (and from :mod:`sopta.testing` in
tests) and never from the private ``sopta._*`` modules.
"""

from ._bench import measure_rate, ratio_record
from ._errors import ConfigError, PluginError, SoptaError
from ._experience import RecordingWorld, TransitionRecorder
from ._hookspecs import hookimpl, hookspec
from ._inputs import checked_input, checked_samples
from ._interfaces import (
    BoolArray,
    BuildContext,
    ControlLaw,
    ExplorationReport,
    Explorer,
    FeatureLearner,
    FloatArray,
    IntArray,
    LearnedControlLaw,
    Learner,
    Option,
    Runner,
    Sensor,
    State,
    Step,
    Transitions,
    World,
)
from ._jobs import THREAD_ENV_VARS, JobFailure, available_cores, limit_threads, run_job
from ._options import ControlLawOption, OptionContext, PrimitiveOption
from ._prototype_kernels import (
    WINNER_NO_UNITS,
    WINNER_NOT_FINITE,
    WINNER_WRONG_LENGTH,
    nearest_two,
    nearest_unit,
    nearest_units,
    smallest,
    squared_distances,
    two_smallest,
)
from ._records import BenchmarkSpec, BenchRecord, ComponentConfig, ComponentSpec
from ._registry import ENTRY_POINT_GROUP, Registry, get_registry
from ._state_io import atomic_write_bytes, load_state, save_state
from ._version import __version__

__all__ = [
    "ENTRY_POINT_GROUP",
    "THREAD_ENV_VARS",
    "WINNER_NOT_FINITE",
    "WINNER_NO_UNITS",
    "WINNER_WRONG_LENGTH",
    "BenchRecord",
    "BoolArray",
    "BenchmarkSpec",
    "BuildContext",
    "ComponentConfig",
    "ComponentSpec",
    "ConfigError",
    "ControlLaw",
    "ControlLawOption",
    "ExplorationReport",
    "Explorer",
    "FeatureLearner",
    "FloatArray",
    "IntArray",
    "JobFailure",
    "LearnedControlLaw",
    "Learner",
    "Option",
    "OptionContext",
    "PluginError",
    "PrimitiveOption",
    "RecordingWorld",
    "Registry",
    "Runner",
    "Sensor",
    "SoptaError",
    "State",
    "Step",
    "TransitionRecorder",
    "Transitions",
    "World",
    "__version__",
    "atomic_write_bytes",
    "available_cores",
    "checked_input",
    "checked_samples",
    "get_registry",
    "hookimpl",
    "hookspec",
    "limit_threads",
    "load_state",
    "measure_rate",
    "nearest_two",
    "nearest_unit",
    "nearest_units",
    "ratio_record",
    "run_job",
    "save_state",
    "smallest",
    "squared_distances",
    "two_smallest",
]
