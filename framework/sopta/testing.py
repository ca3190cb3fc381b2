"""``sopta.testing``: fakes of every interface and the conformance kit, for plugin tests.

**Fakes** (small, deterministic, honest implementations, not mocks): :class:`FakeWorld` (a
corridor), :class:`FakeFeatureLearner` (fixed prototypes), :class:`FakeLearner` (a fixed
policy that records its calls), :class:`FakeControlLaw`, :class:`FakeExplorer`,
:class:`FakeRunner` (serial), and :class:`RecordingFeatureLearner` (keeps what it is fed).

**The conformance kit**, in the spirit of Gymnasium's ``check_env`` and scikit-learn's
``check_estimator``: one function per kind of plugin,

    check_world, check_explorer, check_feature_learner, check_control_law, check_learner,
    check_runner, check_causal_map, check_place_model

each running the contract of its interface (docs/plugins.md states every contract) against a
component built the way the registry builds it: pass the ``ComponentSpec`` your hook returns
(built with ``config``, default: the config model's defaults), the registered name, or a plain
``callable(BuildContext) -> component``. Every check gets a fresh instance (runners: one for all
checks). All checks run whatever the others did; with ``on_fail="raise"`` (default) a
:class:`ConformanceError` (an AssertionError) then lists **every** violation, one line each,
named by the check; ``on_fail="return"`` returns the :class:`CheckResult` list instead.
``expected_failures={check_name: reason}`` records a known failure as ``xfail`` (and fails
once it passes). In a plugin's tests::

    from sopta.testing import check_feature_learner
    from my_plugin import sopta_feature_learners

    def test_my_feature_learner_conforms():
        [spec] = sopta_feature_learners()
        check_feature_learner(spec, {"units": 8})

**Inside pytest**, as scikit-learn's ``parametrize_with_checks``: one decorator gives one test
per check and component (id ``component-check_name``), each failing with its own message, a
known failure a strict xfail::

    from sopta.testing import conformance_checks, parametrize_with_checks

    @parametrize_with_checks([conformance_checks("feature_learner", spec, {"units": 8})])
    def test_conforms(check):
        check()

pytest is imported only by the decorator: the rest of the kit works without it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Literal

import numpy as np

from ._config.records import ComponentConfig
from ._kit.checks._core import CheckResult, ConformanceError, ContractWarning, maker_for
from ._kit.checks.causal_map import causal_map_checks
from ._kit.checks.control_law import control_law_checks
from ._kit.checks.explorer import explorer_checks
from ._kit.checks.feature_learner import default_samples, feature_learner_checks
from ._kit.checks.learner import learner_checks
from ._kit.checks.place_model import place_model_checks
from ._kit.checks.recording import RecordingFeatureLearner
from ._kit.checks.runner import runner_checks
from ._kit.checks.suite import Check, Suite, parametrize_with_checks
from ._kit.fakes import (
    CorridorSensor,
    FakeControlLaw,
    FakeExplorer,
    FakeFeatureLearner,
    FakeLearner,
    FakeRunner,
    FakeWorld,
)
from ._runtime.interfaces import FeatureLearner, FloatArray, World

__all__ = [
    "Check",
    "CheckResult",
    "ConformanceError",
    "ContractWarning",
    "CorridorSensor",
    "FakeControlLaw",
    "FakeExplorer",
    "FakeFeatureLearner",
    "FakeLearner",
    "FakeRunner",
    "FakeWorld",
    "RecordingFeatureLearner",
    "Suite",
    "check_causal_map",
    "check_place_model",
    "check_control_law",
    "check_explorer",
    "check_feature_learner",
    "check_learner",
    "check_runner",
    "check_world",
    "conformance_checks",
    "corridor_with_features",
    "parametrize_with_checks",
]

Config = ComponentConfig | Mapping[str, Any] | None
Failures = Mapping[str, str] | None
OnFail = Literal["raise", "return"]


def corridor_with_features(max_steps: int = 1000) -> tuple[World, FeatureLearner]:
    """The default ground for control-law checks: a 30-cell :class:`FakeWorld` whose episodes
    are cut after ``max_steps`` steps, and 8 fixed prototypes along it."""
    world = FakeWorld(length=30, max_steps=max_steps)
    return world, FakeFeatureLearner.for_world(world, 8)


def check_world(
    world: Any,
    config: Config = None,
    *,
    seed: int = 0,
    steps: int = 200,
    deterministic: bool = True,
    render: bool = False,
    expected_failures: Mapping[str, str] | None = None,
    on_fail: OnFail = "raise",
) -> list[CheckResult]:
    """Check a :class:`sopta.World`: attributes, ``reset`` (seeded), ``steps`` random steps
    (Step fields, types, terminated xor truncated), ``observe`` repeats the reading of the
    current pose, fresh observations and pose copies, ``peek`` changes nothing and equals what
    ``move`` then gives, ``move`` undoes collisions, ``place`` / ``sample_free_pose``,
    ``coverage`` in [0, 1], ``inverse_action`` undoes each action it names, ``draw(ax)`` draws
    the map (skipped, saying which pictures are lost, when not implemented), bad actions raise
    SoptaError, and ``render`` writes a PNG (with ``render=True``). ``deterministic=False``
    skips the checks that compare two runs (a world with sensor noise drawn from its own
    generator)."""
    return _world_suite(
        world,
        config,
        expected_failures,
        seed=seed,
        steps=steps,
        deterministic=deterministic,
        render=render,
    ).run(on_fail)


def _world_suite(
    world: Any,
    config: Config,
    expected_failures: Failures,
    *,
    seed: int = 0,
    steps: int = 200,
    deterministic: bool = True,
    render: bool = False,
) -> Suite:
    from ._kit.checks.world import world_checks

    make, name, _ = maker_for("world", world, config)
    checks = world_checks(make, seed=seed, steps=steps, deterministic=deterministic, render=render)
    return Suite(name, "World", tuple(checks), dict(expected_failures or {}))


def check_feature_learner(
    learner: Any,
    config: Config = None,
    *,
    samples: FloatArray | None = None,
    dim: int = 8,
    seed: int = 0,
    expected_failures: Mapping[str, str] | None = None,
    on_fail: OnFail = "raise",
) -> list[CheckResult]:
    """Check a :class:`sopta.FeatureLearner` on ``samples`` (default: 400 clustered samples of
    length ``dim``): shapes and dtypes, queries against plain numpy (winner, winners,
    activations = -distance, quantization error), read-only prototypes, queries change
    nothing, bad input raises SoptaError, batch boundaries change nothing, seeded, save/load
    exact and continuing equals never stopping, foreign/corrupted/missing files refused, and
    (for a ComponentSpec) ``load=`` present."""
    return _feature_learner_suite(
        learner, config, expected_failures, samples=samples, dim=dim, seed=seed
    ).run(on_fail)


def _feature_learner_suite(
    learner: Any,
    config: Config,
    expected_failures: Failures,
    *,
    samples: FloatArray | None = None,
    dim: int = 8,
    seed: int = 0,
) -> Suite:
    make, name, spec = maker_for("feature_learner", learner, config)
    data = default_samples(dim, 400, seed) if samples is None else np.asarray(samples, float)
    checks = feature_learner_checks(make, spec, samples=data, seed=seed)
    return Suite(name, "FeatureLearner", tuple(checks), dict(expected_failures or {}))


def check_learner(
    learner: Any,
    config: Config = None,
    *,
    n_states: int = 6,
    n_actions: int = 3,
    n_features: int = 6,
    seed: int = 0,
    episodes: int = 12,
    expected_failures: Mapping[str, str] | None = None,
    on_fail: OnFail = "raise",
) -> list[CheckResult]:
    """Check a :class:`sopta.Learner`, built with a context of ``n_states``, ``n_actions`` and
    ``n_features``, on a script of ``episodes`` short episodes (states with activations unless
    the learner says ``needs_features = False``): decisions in range, seeded, ``greedy``
    changes nothing, save/load continues exactly, foreign/corrupted/missing files refused, and
    misuse (step before begin_episode, duration 0, a state it cannot hold) raises SoptaError."""
    return _learner_suite(
        learner,
        config,
        expected_failures,
        n_states=n_states,
        n_actions=n_actions,
        n_features=n_features,
        seed=seed,
        episodes=episodes,
    ).run(on_fail)


def _learner_suite(
    learner: Any,
    config: Config,
    expected_failures: Failures,
    *,
    n_states: int = 6,
    n_actions: int = 3,
    n_features: int = 6,
    seed: int = 0,
    episodes: int = 12,
) -> Suite:
    make, name, _ = maker_for("learner", learner, config)
    checks = learner_checks(
        make,
        n_states=n_states,
        n_actions=n_actions,
        n_features=n_features,
        seed=seed,
        episodes=episodes,
    )
    return Suite(name, "Learner", tuple(checks), dict(expected_failures or {}))


def check_control_law(
    law: Any,
    config: Config = None,
    *,
    world: Callable[[int], tuple[World, FeatureLearner]] | None = None,
    seed: int = 0,
    max_steps: int = 1000,
    expected_failures: Mapping[str, str] | None = None,
    on_fail: OnFail = "raise",
) -> list[CheckResult]:
    """Check a :class:`sopta.ControlLaw` from every primitive action: it acts only through
    ``ctx.step`` (and looks ahead through ``ctx.peek``), returns once the episode has ended,
    terminates on its own within ``max_steps``, drives the same path twice, and climbs the
    feature learner's activation (its path does not change when only the learner's
    ``prototypes`` do; the watched world passes ``inverse_action`` on). ``world(cap)``
    gives a world whose episodes are cut after ``cap`` steps and a trained feature learner
    (default :func:`corridor_with_features`)."""
    return _control_law_suite(
        law, config, expected_failures, world=world, seed=seed, max_steps=max_steps
    ).run(on_fail)


def _control_law_suite(
    law: Any,
    config: Config,
    expected_failures: Failures,
    *,
    world: Callable[[int], tuple[World, FeatureLearner]] | None = None,
    seed: int = 0,
    max_steps: int = 1000,
) -> Suite:
    make, name, _ = maker_for("control_law", law, config)
    checks = control_law_checks(
        make, world or corridor_with_features, seed=seed, max_steps=max_steps
    )
    return Suite(name, "ControlLaw", tuple(checks), dict(expected_failures or {}))


def check_explorer(
    explorer: Any,
    config: Config = None,
    *,
    world: Callable[[], World] | None = None,
    seed: int = 0,
    expected_failures: Mapping[str, str] | None = None,
    on_fail: OnFail = "raise",
) -> list[CheckResult]:
    """Check a :class:`sopta.Explorer` in ``world()`` (default: a 30-cell FakeWorld): a sane
    ExplorationReport, every sensation goes to the feature learner, and seeded."""
    return _explorer_suite(explorer, config, expected_failures, world=world, seed=seed).run(on_fail)


def _explorer_suite(
    explorer: Any,
    config: Config,
    expected_failures: Failures,
    *,
    world: Callable[[], World] | None = None,
    seed: int = 0,
) -> Suite:
    make, name, _ = maker_for("explorer", explorer, config)
    checks = explorer_checks(make, world or (lambda: FakeWorld(length=30)), seed=seed)
    return Suite(name, "Explorer", tuple(checks), dict(expected_failures or {}))


def check_runner(
    runner: Any,
    config: Config = None,
    *,
    seed: int = 0,
    items: int = 8,
    expected_failures: Mapping[str, str] | None = None,
    on_fail: OnFail = "raise",
) -> list[CheckResult]:
    """Check a :class:`sopta.Runner` with ``items`` jobs: every index delivered once, in the
    calling process, results equal to calling the jobs here, no items is fine, the first
    failing job raises a SoptaError naming the job with its traceback, the runner maps again
    after a failure, and ``close()`` twice is fine. One runner serves every check."""
    return _runner_suite(runner, config, expected_failures, seed=seed, items=items).run(on_fail)


def _runner_suite(
    runner: Any, config: Config, expected_failures: Failures, *, seed: int = 0, items: int = 8
) -> Suite:
    make, name, _ = maker_for("runner", runner, config)
    checks, close = runner_checks(make, seed=seed, items=items)
    return Suite(name, "Runner", tuple(checks), dict(expected_failures or {}), cleanup=close)


def check_causal_map(
    causal_map: Any,
    config: Config = None,
    *,
    n_states: int = 7,
    n_options: int = 4,
    seed: int = 0,
    expected_failures: Mapping[str, str] | None = None,
    on_fail: OnFail = "raise",
) -> list[CheckResult]:
    """Check a :class:`sopta.CausalMap`, built with a context of ``n_states`` and
    ``n_options`` (``n_actions``), on random executions: it starts empty, counts every execution
    (goals and cut executions are not transitions; outcomes most frequent first), batch
    boundaries change nothing, save/load answers every query alike, foreign/corrupted/missing
    files refused, and states or options out of range raise SoptaError."""
    return _causal_map_suite(
        causal_map, config, expected_failures, n_states=n_states, n_options=n_options, seed=seed
    ).run(on_fail)


def _causal_map_suite(
    causal_map: Any,
    config: Config,
    expected_failures: Failures,
    *,
    n_states: int = 7,
    n_options: int = 4,
    seed: int = 0,
) -> Suite:
    make, name, _ = maker_for("causal_map", causal_map, config)
    checks = causal_map_checks(make, n_states=n_states, n_options=n_options, seed=seed)
    return Suite(name, "CausalMap", tuple(checks), dict(expected_failures or {}))


def check_place_model(
    place_model: Any,
    config: Config = None,
    *,
    n_views: int = 6,
    n_options: int = 3,
    seed: int = 0,
    expected_failures: Mapping[str, str] | None = None,
    on_fail: OnFail = "raise",
) -> list[CheckResult]:
    """Check a :class:`sopta.PlaceModel`, built with a context of ``n_views`` (``n_states``)
    and ``n_options`` (``n_actions``) and fitted on episodes of a small aliased ring world:
    places in ``range(n_places)``, ``predict_views`` a distribution over the views that changes
    nothing, the fit deterministic, save/load estimating and predicting alike, and
    foreign/corrupted/missing files refused."""
    return _place_model_suite(
        place_model, config, expected_failures, n_views=n_views, n_options=n_options, seed=seed
    ).run(on_fail)


def _place_model_suite(
    place_model: Any,
    config: Config,
    expected_failures: Failures,
    *,
    n_views: int = 6,
    n_options: int = 3,
    seed: int = 0,
) -> Suite:
    make, name, _ = maker_for("place_model", place_model, config)
    checks = place_model_checks(make, n_views=n_views, n_options=n_options, seed=seed)
    return Suite(name, "PlaceModel", tuple(checks), dict(expected_failures or {}))


#: the suite of each kind of component, by the registry's kind names
_SUITES: dict[str, Callable[..., Suite]] = {
    "world": _world_suite,
    "explorer": _explorer_suite,
    "feature_learner": _feature_learner_suite,
    "control_law": _control_law_suite,
    "learner": _learner_suite,
    "runner": _runner_suite,
    "causal_map": _causal_map_suite,
    "place_model": _place_model_suite,
}


def conformance_checks(
    kind: str,
    component: Any,
    config: Config = None,
    *,
    expected_failures: Mapping[str, str] | None = None,
    **options: Any,
) -> Suite:
    """The checks ``check_<kind>`` would run, as a :class:`Suite` for
    :func:`parametrize_with_checks`: ``kind`` is ``world``, ``explorer``, ``feature_learner``,
    ``control_law``, ``learner``, ``runner``, ``causal_map`` or ``place_model``;
    ``component``, ``config``, ``expected_failures`` and the keyword ``options`` are those of
    ``check_<kind>`` (``world=``, ``seed=``, ``samples=``, ...). Nothing is built until a
    check runs."""
    if kind not in _SUITES:
        raise ValueError(f"conformance_checks: unknown kind {kind!r}; known: {sorted(_SUITES)}")
    return _SUITES[kind](component, config, expected_failures, **options)
