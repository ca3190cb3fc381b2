"""The conformance kit catches what it promises: each check fails a component broken in the
way the check describes (and only that check), every violation is reported at once, and the
kit's options (expected failures, returned results, specs and configs) work."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal, TypeVar

import numpy as np
import pytest
from pydantic import Field

import sopta
from sopta.testing import (
    ConformanceError,
    FakeControlLaw,
    FakeExplorer,
    FakeFeatureLearner,
    FakeLearner,
    FakeRunner,
    FakeWorld,
    check_control_law,
    check_explorer,
    check_feature_learner,
    check_learner,
    check_runner,
    check_world,
    conformance_checks,
)

T = TypeVar("T")
R = TypeVar("R")


def failed(results: list[Any]) -> dict[str, str]:
    return {r.check: r.message for r in results if r.status == "failed"}


# -- worlds ---------------------------------------------------------------------------------
class SharedObservation(FakeWorld):
    def observe(self) -> np.ndarray:
        if not hasattr(self, "_cache"):
            self._cache = super().observe()
        self._cache[:] = super().observe()
        return self._cache


class PeekMoves(FakeWorld):
    def peek(self, action: int) -> np.ndarray:
        observation, _ = self.move(action)
        return observation


class AcceptsAnyAction(FakeWorld):
    def _moved(self, action: int) -> tuple[np.ndarray, bool]:
        return super()._moved(action % 4)


class BothFlags(FakeWorld):
    def step(self, action: int) -> sopta.Step:
        step = super().step(action)
        return step._replace(truncated=step.terminated or step.truncated)


class Unseeded(FakeWorld):
    def reset(self, rng: np.random.Generator, *, random_start: bool = False) -> np.ndarray:
        return super().reset(np.random.default_rng(), random_start=random_start)


class CoverageAboveOne(FakeWorld):
    def coverage(self, positions: np.ndarray) -> float:
        return 2.0


class CollisionNotUndone(FakeWorld):
    def move(self, action: int) -> tuple[np.ndarray, bool]:
        _, collided = super().move(action)
        if collided:
            self._pose[0] += 0.5
        return self.observe(), collided


class MovableGoal(FakeWorld):
    """The corridor with a goal point that can move: the episode ends within 0.5 of it."""

    def __init__(self, length: int = 10, max_steps: int = 100) -> None:
        super().__init__(length=length, max_steps=max_steps)
        self.point = np.array([float(length), 0.0])

    def step(self, action: int) -> sopta.Step:
        step = super().step(action)
        at_goal = bool(np.hypot(*(self._pose[:2] - self.point)) <= 0.5)
        truncated = step.truncated and not at_goal
        return step._replace(terminated=at_goal, truncated=truncated)

    def goal_region(self) -> tuple[np.ndarray, float]:
        return self.point.copy(), 0.5

    def move_goal(self, goal: np.ndarray) -> None:
        point = np.asarray(goal, dtype=np.float64)
        if point.shape != (2,) or not np.all(np.isfinite(point)):
            raise sopta.SoptaError(f"corridor: a goal is a finite (x, y), got {goal!r}")
        self.point = point.copy()


class GoalWithoutRegion(MovableGoal):
    def goal_region(self) -> None:  # type: ignore[override]
        return None


class GoalIgnoredByTheTask(MovableGoal):
    def move_goal(self, goal: np.ndarray) -> None:
        super().move_goal(goal)
        self.point = np.array([float(self.length), 0.0])  # the task keeps its old goal...
        self.told = np.asarray(goal, dtype=np.float64)

    def goal_region(self) -> tuple[np.ndarray, float]:
        return getattr(self, "told", self.point).copy(), 0.5  # ...while it says it moved


class AnyGoalAccepted(MovableGoal):
    def move_goal(self, goal: np.ndarray) -> None:
        self.point = np.resize(np.asarray(goal, dtype=np.float64), 2)


def test_check_world_accepts_a_movable_goal_and_skips_a_world_without_one() -> None:
    results = {r.check: r for r in check_world(lambda ctx: MovableGoal(6, 40), on_fail="return")}
    assert results["check_world_goal"].status == "passed"
    results = {r.check: r for r in check_world(lambda ctx: FakeWorld(6), on_fail="return")}
    assert results["check_world_goal"].status == "skipped"


@pytest.mark.parametrize(
    ("world", "fragment"),
    [
        (GoalWithoutRegion, "World.goal_region() is None"),
        (GoalIgnoredByTheTask, "termination must follow the goal"),
        (AnyGoalAccepted, "World.move_goal was accepted (expected sopta.SoptaError)"),
    ],
)
def test_check_world_catches_a_goal_that_does_not_move(
    world: type[FakeWorld], fragment: str
) -> None:
    problems = failed(check_world(lambda ctx: world(length=6, max_steps=40), on_fail="return"))
    assert "check_world_goal" in problems, problems
    assert fragment in problems["check_world_goal"]


class NoisyObserve(FakeWorld):
    """Draws new sensor noise at every observe(), not once per pose change."""

    def observe(self) -> np.ndarray:
        return super().observe() + np.random.default_rng().normal(0.0, 0.01, self.sensor.size)


class WrongInverse(FakeWorld):
    def inverse_action(self, action: int) -> int:
        return action  # ahead is not undone by ahead


class InverseOutOfRange(FakeWorld):
    def inverse_action(self, action: int) -> int:
        return 7


@pytest.mark.parametrize(
    ("world", "check", "fragment"),
    [
        (SharedObservation, "check_world_observations_are_fresh", "fresh array"),
        (NoisyObserve, "check_world_observations_are_fresh", "gave two readings"),
        (WrongInverse, "check_world_inverse_action_undoes", "inverse_action(0) = 0, but"),
        (InverseOutOfRange, "check_world_inverse_action_undoes", "must be an action 0..3"),
        (PeekMoves, "check_world_peek_changes_nothing", "moved the robot"),
        (AcceptsAnyAction, "check_world_refuses_bad_actions", "World.step(4) was accepted"),
        (BothFlags, "check_world_step_fields", "both terminated and truncated"),
        (Unseeded, "check_world_reset_is_seeded", "same seed"),
        (CoverageAboveOne, "check_world_coverage", "float in [0, 1]"),
        (CollisionNotUndone, "check_world_move", "colliding move is undone"),
    ],
)
def test_check_world_catches(world: type[FakeWorld], check: str, fragment: str) -> None:
    problems = failed(check_world(lambda ctx: world(length=6, max_steps=40), on_fail="return"))
    assert check in problems, problems
    assert fragment in problems[check]


# -- feature learners -----------------------------------------------------------------------
def prototypes(ctx: sopta.BuildContext) -> np.ndarray:
    return np.random.default_rng(ctx.seed).uniform(1.0, 8.0, (5, ctx.observation_size))


class WritablePrototypes(FakeFeatureLearner):
    @property
    def prototypes(self) -> np.ndarray:
        self._prototypes.flags.writeable = True
        return self._prototypes


class FarthestWinner(FakeFeatureLearner):
    def winner(self, x: np.ndarray) -> int:
        diff = self._prototypes - x
        return int(np.einsum("ij,ij->i", diff, diff).argmax())

    def winners(self, samples: np.ndarray) -> np.ndarray:
        return np.array([self.winner(x) for x in samples], dtype=np.int64)


class NoInputChecks(FakeFeatureLearner):
    def winner(self, x: np.ndarray) -> int:
        return 0


class BatchDependent(FakeFeatureLearner):
    def partial_fit(self, samples: np.ndarray) -> None:
        super().partial_fit(samples)
        if len(samples):
            self._prototypes = self._prototypes * 0 + samples.mean(axis=0)


class ForgetsOnSave(FakeFeatureLearner):
    @classmethod
    def load(cls, path: str | Path) -> FakeFeatureLearner:
        loaded = FakeFeatureLearner.load(path)
        return cls(loaded.prototypes + 1.0)


class LoadsAnything(FakeFeatureLearner):
    @classmethod
    def load(cls, path: str | Path) -> FakeFeatureLearner:
        try:
            return FakeFeatureLearner.load(path)
        except sopta.SoptaError:
            return cls(np.ones((2, 8)))


@pytest.mark.parametrize(
    ("learner", "check", "fragment"),
    [
        (
            WritablePrototypes,
            "check_feature_learner_prototypes_are_read_only",
            "changed the learner",
        ),
        (FarthestWinner, "check_feature_learner_queries_agree_with_numpy", "not the nearest"),
        (NoInputChecks, "check_feature_learner_refuses_bad_input", "winner(x) of length 9"),
        (BatchDependent, "check_feature_learner_batch_boundaries_change_nothing", "in pieces"),
        (ForgetsOnSave, "check_feature_learner_save_load_round_trip", "differs from the saved"),
        (LoadsAnything, "check_feature_learner_refuses_foreign_files", "a truncated file"),
    ],
)
def test_check_feature_learner_catches(
    learner: type[FakeFeatureLearner], check: str, fragment: str
) -> None:
    problems = failed(check_feature_learner(lambda ctx: learner(prototypes(ctx)), on_fail="return"))
    assert check in problems, problems
    assert fragment in problems[check]


def test_check_feature_learner_catches_an_unseeded_factory_and_a_missing_loader() -> None:
    rng = np.random.default_rng()

    class Config(sopta.ComponentConfig):
        type: Literal["unseeded"] = "unseeded"

    spec = sopta.ComponentSpec(
        "unseeded",
        lambda config, ctx: FakeFeatureLearner(rng.uniform(1, 8, (5, ctx.observation_size))),
        Config,
        "draws from a generator of its own",
    )
    problems = failed(check_feature_learner(spec, on_fail="return"))
    assert "check_feature_learner_is_seeded" in problems
    assert "has no load=" in problems["check_feature_learner_spec_has_loader"]


# -- learners -------------------------------------------------------------------------------
def fake_learner(cls: type[FakeLearner]) -> Callable[[sopta.BuildContext], FakeLearner]:
    return lambda ctx: cls(1, n_states=ctx.n_states, n_features=ctx.n_features)


class OutOfRange(FakeLearner):
    def step(self, reward: float, duration: int, state: sopta.State) -> int:
        super().step(reward, duration, state)
        return 99


class GreedyExplores(FakeLearner):
    def greedy(self, state: sopta.State) -> int:
        self.action = (self.action + 1) % 3
        return self.action


class Random(FakeLearner):
    def begin_episode(self, state: sopta.State) -> int:
        super().begin_episode(state)
        return int(np.random.default_rng().integers(3))


class LosesStateOnSave(FakeLearner):
    def begin_episode(self, state: sopta.State) -> int:
        super().begin_episode(state)
        self.action = (self.action + 1) % 3
        return self.action

    def load(self, path: str | Path) -> None:
        super().load(path)
        self.action = 0


class NoMisuseChecks(FakeLearner):
    def _check(self, state: sopta.State, duration: int | None = None) -> None:
        pass


class LoadsAnythingLearner(FakeLearner):
    def load(self, path: str | Path) -> None:
        pass


class BadGamma(FakeLearner):
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.gamma = 1.5


@pytest.mark.parametrize(
    ("learner", "check", "fragment"),
    [
        (OutOfRange, "check_learner_decisions_in_range", "got 99"),
        (GreedyExplores, "check_learner_greedy_changes_nothing", "changed later decisions"),
        (Random, "check_learner_is_seeded", "different decisions"),
        (LosesStateOnSave, "check_learner_save_load_round_trip", "greedy choice differs"),
        (NoMisuseChecks, "check_learner_reports_misuse", "before begin_episode()"),
        (LoadsAnythingLearner, "check_learner_refuses_foreign_files", "a truncated file"),
        (BadGamma, "check_learner_attributes", "gamma must be"),
    ],
)
def test_check_learner_catches(learner: type[FakeLearner], check: str, fragment: str) -> None:
    problems = failed(check_learner(fake_learner(learner), on_fail="return"))
    assert check in problems, problems
    assert fragment in problems[check]


# -- control laws ---------------------------------------------------------------------------
class BypassesContext(FakeControlLaw):
    def run(self, ctx: sopta.OptionContext, action: int) -> None:
        ctx._world.move(action)  # digs out the world the context keeps to itself
        super().run(ctx, action)


class PeeksUncounted(FakeControlLaw):
    def run(self, ctx: sopta.OptionContext, action: int) -> None:
        ctx._world.peek(action)  # a look-ahead past the counter
        super().run(ctx, action)


class ReadsThePose(FakeControlLaw):
    def run(self, ctx: sopta.OptionContext, action: int) -> None:
        if ctx.true_pose[0] >= 0.0:  # a privilege of diagnostics, not of a control law
            super().run(ctx, action)


class AsksTheWorld(FakeControlLaw):
    def run(self, ctx: sopta.OptionContext, action: int) -> None:
        ctx.world.pose  # noqa: B018  (what issue 18 found a hill climber could do)
        super().run(ctx, action)


class IgnoresDone(FakeControlLaw):
    def run(self, ctx: sopta.OptionContext, action: int) -> None:
        for _ in range(self.steps):
            ctx.step(action)


class NeverStops(FakeControlLaw):
    def run(self, ctx: sopta.OptionContext, action: int) -> None:
        while ctx.step(1 - action % 2 if action < 2 else action):
            pass


class Wandering(FakeControlLaw):
    def run(self, ctx: sopta.OptionContext, action: int) -> None:
        for action in np.random.default_rng().integers(0, 4, size=6).tolist():
            if not ctx.step(action):
                return


class ClimbsThePrototypes(FakeControlLaw):
    """Hill climbing on the distance to ``features.prototypes``, not on the learner's
    activation (what learned_hill_climbing did before issue 26)."""

    def run(self, ctx: sopta.OptionContext, action: int) -> None:
        for _ in range(self.steps):
            w = ctx.features.prototypes[ctx.winner]
            here = float(np.linalg.norm(ctx.observation - w))
            rises = [here - float(np.linalg.norm(ctx.peek(a) - w)) for a in range(4)]
            best = int(np.argmax(rises))
            if rises[best] <= 0.0 or not ctx.step(best):
                return


@pytest.mark.parametrize(
    ("law", "check", "fragment"),
    [
        (BypassesContext, "check_control_law_acts_only_through_ctx_step", "{'move': 1}"),
        (
            ClimbsThePrototypes,
            "check_control_law_follows_the_learners_activation",
            "climbs something other than the learner's activation",
        ),
        (PeeksUncounted, "check_control_law_acts_only_through_ctx_step", "counted only 0"),
        (ReadsThePose, "check_control_law_acts_only_through_ctx_step", "simulator's pose"),
        (AsksTheWorld, "check_control_law_acts_only_through_ctx_step", "not its to read"),
        (IgnoresDone, "check_control_law_stops_when_the_episode_ends", "stepped after ctx.done"),
        (NeverStops, "check_control_law_terminates_on_its_own", "still running after 200"),
        (Wandering, "check_control_law_is_deterministic", "different paths"),
    ],
)
def test_check_control_law_catches(law: type[FakeControlLaw], check: str, fragment: str) -> None:
    problems = failed(check_control_law(lambda ctx: law(5), max_steps=200, on_fail="return"))
    assert check in problems, problems
    assert fragment in problems[check]


@pytest.mark.parametrize(
    ("law", "config"),
    [
        ("hill_climbing", {"mode": "sampled"}),
        ("hill_climbing", {"forbid_inverse": True}),
        ("learned_hill_climbing", {"forbid_inverse": True}),
        ("compound_hill_climbing", {"mode": "sampled"}),
    ],
)
def test_check_control_law_can_check_a_law_that_undoes_its_moves(
    law: str, config: dict[str, object]
) -> None:
    # the kit's watched world passes World.inverse_action on: a sampled climb (each sample
    # undone by the inverse primitive) and forbid_inverse are checked, not refused
    check_control_law(law, config)


# -- explorers ------------------------------------------------------------------------------
class SkipsTheLearner(FakeExplorer):
    def explore(self, world: sopta.World, learner: Any, rng: np.random.Generator) -> Any:
        report = super().explore(
            world, FakeFeatureLearner(np.ones((1, world.observation_size))), rng
        )
        learner.partial_fit(world.observe()[None, :])
        return report


class UnseededExplorer(FakeExplorer):
    def explore(self, world: sopta.World, learner: Any, rng: np.random.Generator) -> Any:
        return super().explore(world, learner, np.random.default_rng())


class BadCoverage(FakeExplorer):
    def explore(self, world: sopta.World, learner: Any, rng: np.random.Generator) -> Any:
        report = super().explore(world, learner, rng)
        return sopta.ExplorationReport(report.steps, report.restarts, report.collisions, 1.5)


@pytest.mark.parametrize(
    ("explorer", "check", "fragment"),
    [
        (SkipsTheLearner, "check_explorer_trains_the_learner", "every sensation"),
        (UnseededExplorer, "check_explorer_is_seeded", "different sensations"),
        (BadCoverage, "check_explorer_report", "coverage must be in [0, 1]"),
    ],
)
def test_check_explorer_catches(explorer: type[FakeExplorer], check: str, fragment: str) -> None:
    problems = failed(check_explorer(lambda ctx: explorer(40), on_fail="return"))
    assert check in problems, problems
    assert fragment in problems[check]


# -- runners --------------------------------------------------------------------------------
class DropsTheLast(FakeRunner):
    def map(
        self, fn: Callable[[T], R], items: Sequence[T], on_result: Callable[[int, R], None]
    ) -> None:
        super().map(fn, items[:-1], on_result)


class RawErrors(FakeRunner):
    def map(
        self, fn: Callable[[T], R], items: Sequence[T], on_result: Callable[[int, R], None]
    ) -> None:
        for index, item in enumerate(items):
            on_result(index, fn(item))


class SwallowsErrors(FakeRunner):
    def map(
        self, fn: Callable[[T], R], items: Sequence[T], on_result: Callable[[int, R], None]
    ) -> None:
        try:
            super().map(fn, items, on_result)
        except sopta.SoptaError:
            pass


class ShiftedIndices(FakeRunner):
    def map(
        self, fn: Callable[[T], R], items: Sequence[T], on_result: Callable[[int, R], None]
    ) -> None:
        super().map(fn, items, lambda i, r: on_result((i + 1) % len(items), r))


@pytest.mark.parametrize(
    ("runner", "check", "fragment"),
    [
        (DropsTheLast, "check_runner_delivers_every_result_once", "expected each of 0..7 once"),
        (RawErrors, "check_runner_reports_the_failing_job", "surfaced as ValueError"),
        (SwallowsErrors, "check_runner_reports_the_failing_job", "returned normally"),
        (ShiftedIndices, "check_runner_gives_the_serial_results", "other results"),
    ],
)
def test_check_runner_catches(runner: type[FakeRunner], check: str, fragment: str) -> None:
    problems = failed(check_runner(lambda ctx: runner(), on_fail="return"))
    assert check in problems, problems
    assert fragment in problems[check]


# -- the kit itself -------------------------------------------------------------------------
class TwiceBroken(PeekMoves, CoverageAboveOne):
    pass


def test_every_violation_is_reported_at_once() -> None:
    with pytest.raises(ConformanceError) as info:
        check_world(lambda ctx: TwiceBroken(length=6))
    message = str(info.value)
    assert message.startswith("test_every_violation_is_reported_at_once.<locals>.<lambda> breaks")
    assert "- check_world_peek_changes_nothing: " in message
    assert "- check_world_coverage: " in message
    assert info.value.failures and isinstance(info.value, AssertionError)


def test_a_component_that_crashes_is_a_violation_not_a_crash_of_the_kit() -> None:
    class Crashes(FakeWorld):
        def coverage(self, positions: np.ndarray) -> float:
            raise KeyError("boom")

    problems = failed(check_world(lambda ctx: Crashes(length=6), on_fail="return"))
    assert problems["check_world_coverage"].startswith("raised KeyError: 'boom' (at ")


def test_expected_failures_are_xfail_and_fail_once_fixed() -> None:
    results = check_world(
        lambda ctx: CoverageAboveOne(length=6),
        expected_failures={"check_world_coverage": "a known bug"},
    )
    status = {r.check: r.status for r in results}
    assert status["check_world_coverage"] == "xfail"
    with pytest.raises(ConformanceError, match="passes now, though expected_failures says"):
        check_world(
            lambda ctx: FakeWorld(length=6),
            expected_failures={"check_world_coverage": "a known bug"},
        )
    with pytest.raises(ValueError, match="names no check"):
        check_world(lambda ctx: FakeWorld(length=6), expected_failures={"check_typo": "x"})


class FixedStepsConfig(sopta.ComponentConfig):
    type: Literal["fixed"] = "fixed"
    steps: int = Field(3, gt=0)


def test_a_spec_is_built_with_its_config_and_named_in_the_report() -> None:
    spec = sopta.ComponentSpec(
        "fixed", lambda config, ctx: IgnoresDone(config.steps), FixedStepsConfig, "x"
    )
    check_control_law(spec)  # 3 steps never outlast the 3-step episode
    with pytest.raises(
        ConformanceError,
        match=r"(?s)^fixed breaks .* check_control_law_stops_when_",
    ):
        check_control_law(spec, {"steps": 8})
    with pytest.raises(ConformanceError, match=r"^fixed breaks"):
        check_control_law(spec, FixedStepsConfig(steps=8))


def test_a_registered_name_is_looked_up_in_the_registry() -> None:
    results = check_learner("sarsa_lambda")
    assert results[0].component == "sarsa_lambda"
    with pytest.raises(sopta.PluginError, match="unknown learner type 'nope'"):
        check_learner("nope")


# -- the kit inside pytest ------------------------------------------------------------------
#: pytest in a subprocess, without this project's addopts (its -m 'not slow')
PYTEST = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts="]
PYTEST_FILE = """
import numpy as np
from sopta.testing import FakeWorld, conformance_checks, parametrize_with_checks


class AcceptsAnyAction(FakeWorld):
    def _moved(self, action):
        return super()._moved(action % 4)


class CoverageAboveOne(FakeWorld):
    def coverage(self, positions):
        return 2.0


class Crashes(FakeWorld):
    def coverage(self, positions):
        raise KeyError("boom")


def broken(ctx):
    return type("Broken", (AcceptsAnyAction, CoverageAboveOne), {})(length=6)


def known_bug(ctx):
    return CoverageAboveOne(length=6)


def fixed_bug(ctx):
    return FakeWorld(length=6)


def crashes(ctx):
    return Crashes(length=6)


@parametrize_with_checks(
    [
        conformance_checks("world", broken, steps=50),
        conformance_checks(
            "world", known_bug, expected_failures={"check_world_coverage": "a known bug"}
        ),
        conformance_checks(
            "world", fixed_bug, expected_failures={"check_world_coverage": "fixed since"}
        ),
        conformance_checks("world", crashes),
    ]
)
def test_conforms(check):
    check()
"""


def _pytest_outcomes(tmp_path: Path) -> tuple[dict[str, tuple[str, str, str]], str]:
    """Run PYTEST_FILE under pytest; each test's (outcome, message, report) by test id."""
    import subprocess
    import xml.etree.ElementTree as ET

    (tmp_path / "test_plugin_kit.py").write_text(PYTEST_FILE, encoding="utf-8")
    report = tmp_path / "report.xml"
    result = subprocess.run(
        [*PYTEST, f"--junitxml={report}", "test_plugin_kit.py"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=False,
    )
    outcomes: dict[str, tuple[str, str, str]] = {}
    for case in ET.parse(report).getroot().iter("testcase"):
        test_id = case.attrib["name"].removeprefix("test_conforms[").removesuffix("]")
        children = [c for c in case if c.tag in ("failure", "error", "skipped")]
        if not children:
            outcomes[test_id] = ("passed", "", "")
        else:
            child = children[0]
            outcomes[test_id] = (child.tag, child.attrib.get("message", ""), child.text or "")
    return outcomes, result.stdout


def test_parametrize_with_checks_gives_one_test_per_check_each_with_its_own_message(
    tmp_path: Path,
) -> None:
    outcomes, stdout = _pytest_outcomes(tmp_path)
    broken = {k.removeprefix("broken-"): v for k, v in outcomes.items() if k.startswith("broken-")}
    every = len(conformance_checks("world", FakeWorld, steps=50).checks)
    assert len(broken) == every, stdout  # every check of sopta.World, one test each
    failed_checks = {check for check, (outcome, _, _) in broken.items() if outcome == "failure"}
    assert failed_checks == {"check_world_refuses_bad_actions", "check_world_coverage"}, stdout
    actions = broken["check_world_refuses_bad_actions"][1]
    assert "broken breaks 1 contract(s) of sopta.World" in actions
    assert "- check_world_refuses_bad_actions: " in actions
    assert "check_world_coverage" not in actions  # its own message only
    assert "- check_world_coverage: " in broken["check_world_coverage"][1]
    assert broken["check_world_render"][0] == "skipped"  # does not apply without render=True
    assert broken["check_world_attributes"][0] == "passed"


def test_parametrize_with_checks_marks_known_failures_strict_xfail(tmp_path: Path) -> None:
    outcomes, stdout = _pytest_outcomes(tmp_path)
    assert outcomes["known_bug-check_world_coverage"][0] == "skipped", stdout  # junit's xfail
    assert "a known bug" in outcomes["known_bug-check_world_coverage"][1]
    outcome, message, _ = outcomes["fixed_bug-check_world_coverage"]
    assert outcome == "failure" and "XPASS(strict)" in message and "fixed since" in message
    # a crash fails its test with the component's own traceback
    outcome, _, report = outcomes["crashes-check_world_coverage"]
    assert outcome == "failure" and 'raise KeyError("boom")' in report, report
    assert outcomes["crashes-check_world_attributes"][0] == "passed"


def test_the_kit_works_without_pytest_but_the_decorator_says_it_needs_it() -> None:
    import subprocess

    code = (
        "import sys; sys.modules['pytest'] = None\n"
        "from sopta.testing import FakeWorld, check_world, conformance_checks,"
        " parametrize_with_checks\n"
        "import sopta\n"
        "check_world(lambda ctx: FakeWorld(length=6))\n"
        "suite = conformance_checks('world', lambda ctx: FakeWorld(length=6))\n"
        "assert {r.status for r in suite.run()} == {'passed', 'skipped'}\n"
        "try:\n"
        "    parametrize_with_checks([suite])\n"
        "except sopta.SoptaError as exc:\n"
        "    print(exc)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stderr
    assert "parametrize_with_checks needs pytest" in result.stdout


def test_conformance_checks_refuse_an_unknown_kind_and_unknown_expected_failures() -> None:
    from sopta.testing import conformance_checks, parametrize_with_checks

    with pytest.raises(ValueError, match="unknown kind 'worlds'"):
        conformance_checks("worlds", lambda ctx: FakeWorld(length=6))
    with pytest.raises(ValueError, match="names no check"):
        conformance_checks("world", lambda ctx: FakeWorld(), expected_failures={"check_x": "?"})
    with pytest.raises(TypeError, match="conformance_checks"):
        parametrize_with_checks([check_world])  # type: ignore[list-item]
    with pytest.raises(ValueError, match="no checks"):
        parametrize_with_checks([])


def test_the_context_hands_a_control_law_a_view_of_the_world() -> None:
    """ctx.world has the primitives, the sensor, the inverses and a counted peek; not the pose,
    nor step, move or place."""
    world = FakeWorld(length=10, goal=10, max_steps=50)
    features = FakeFeatureLearner.for_world(world, 5)
    ctx = sopta.OptionContext(world, features, 1.0, world.reset(np.random.default_rng(0)))
    view = ctx.world
    assert view.action_names == tuple(world.action_names) and view.n_actions == world.n_actions
    assert view.inverse_action(0) == world.inverse_action(0) and view.sensor is world.sensor
    np.testing.assert_array_equal(view.peek(0), world.peek(0))
    assert (ctx.peeks, ctx.episode_peeks) == (1, 1)  # through the view, counted
    for name in ("pose", "step", "move", "place", "reset"):
        with pytest.raises(AttributeError, match=f"ctx.world.{name}: a control law sees only"):
            getattr(view, name)
    np.testing.assert_array_equal(ctx.true_pose, world.pose)


def test_a_learner_whose_prototypes_are_real_samples_passes_the_kit() -> None:
    """k-medoids: prototypes that are samples themselves. The default quantization_error and
    winners measure distances exactly (not |x|^2 - 2 x.w + |w|^2, which put a sample 1e-7 away
    from itself), so the kit's comparison with plain numpy holds."""
    from sopta._kit.checks.feature_learner import default_samples

    samples = default_samples(8, 400, 0) * 1000.0  # large ranges: the expansion cancels worst
    medoids = samples[[0, 50, 100, 150, 200]]
    learner = FakeFeatureLearner(medoids)
    assert learner.quantization_error(medoids) == 0.0
    assert learner.winners(medoids).tolist() == [0, 1, 2, 3, 4]
    problems = failed(
        check_feature_learner(
            lambda ctx: FakeFeatureLearner(medoids), samples=samples, on_fail="return"
        )
    )
    assert "check_feature_learner_queries_agree_with_numpy" not in problems, problems


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_checked_input_refuses_non_finite_values(bad: float) -> None:
    x = np.ones(5)
    x[3] = bad
    with pytest.raises(sopta.SoptaError, match=r"som: input value 3 is .*NaN or infinite"):
        sopta.checked_input(x, 5, "som")
    # finite values whose sum would overflow are still finite
    assert sopta.checked_input(np.full(5, 1e308), 5, "som") is not None


def test_check_world_checks_inverse_action_and_draw() -> None:
    """laser_maze undoes each primitive with its inverse and draws its map; FakeWorld draws
    none, and the kit says what that costs instead of passing in silence."""
    statuses = {r.check: r for r in check_world("laser_maze", on_fail="return")}
    assert statuses["check_world_inverse_action_undoes"].status == "passed"
    assert statuses["check_world_draw"].status == "passed"
    fake = {r.check: r for r in check_world(lambda ctx: FakeWorld(length=6), on_fail="return")}
    assert fake["check_world_inverse_action_undoes"].status == "passed"
    assert fake["check_world_draw"].status == "skipped"
    assert "sopta map" in fake["check_world_draw"].message
