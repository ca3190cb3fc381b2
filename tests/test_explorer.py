"""The ``random_walk`` explorer: held actions, restarts, every sensation fed in order, coverage."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pydantic import ValidationError

import sopta
from sopta.testing import FakeFeatureLearner, FakeWorld
from sopta_plugins.random_walk import LowCoverageWarning, RandomWalkConfig, RandomWalkExplorer


class RecordingWorld(FakeWorld):
    """A FakeWorld that remembers the actions it was given and where it was placed."""

    def __init__(self, length: int = 30) -> None:
        super().__init__(length=length)
        self.actions: list[int] = []
        self.placed: list[float] = []

    def move(self, action: int) -> tuple[np.ndarray, bool]:
        self.actions.append(action)
        return super().move(action)

    def place(self, pose: np.ndarray) -> np.ndarray:
        self.placed.append(float(pose[0]))
        return super().place(pose)


class RecordingLearner(FakeFeatureLearner):
    def __init__(self, world: FakeWorld) -> None:
        super().__init__(FakeFeatureLearner.for_world(world).prototypes)
        self.seen: list[np.ndarray] = []
        self.batch_sizes: list[int] = []

    def partial_fit(self, samples: np.ndarray) -> None:
        super().partial_fit(samples)
        self.seen.extend(np.array(samples))
        self.batch_sizes.append(len(samples))


def walk(
    world: FakeWorld | None = None, seed: int = 0, **values: object
) -> tuple[
    sopta.ExplorationReport, RecordingWorld | FakeWorld, RecordingLearner, RandomWalkExplorer
]:
    world = world or RecordingWorld()
    learner = RecordingLearner(world)
    explorer = RandomWalkExplorer(RandomWalkConfig(**values))  # type: ignore[arg-type]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LowCoverageWarning)
        report = explorer.explore(world, learner, np.random.default_rng(seed))
    return report, world, learner, explorer


def test_every_sensation_reaches_the_learner_in_order() -> None:
    world = RecordingWorld()
    report, _, learner, explorer = walk(world, steps=1000, restart_every=100, batch_size=64)
    assert report.steps == 1000 and report.restarts == 9
    # one sensation per step plus one at the first pose and at each restart
    assert learner.samples_seen == 1000 + 1 + 9 == len(explorer.positions)
    assert max(learner.batch_sizes) == 64
    expected = [world.sensor.sense(np.array([x, 0.0, 0.0])) for x in explorer.positions[:, 0]]
    np.testing.assert_array_equal(np.array(learner.seen), np.array(expected))
    assert len(world.placed) == 9


def test_the_walk_starts_at_the_task_start_or_anywhere() -> None:
    _, _, _, explorer = walk(steps=5, restart_every=None)
    assert explorer.positions[0, 0] == 0.0  # FakeWorld's task start
    starts = {walk(steps=5, start="random", seed=s)[3].positions[0, 0] for s in range(8)}
    assert len(starts) > 1


def test_restarts_raise_coverage_and_a_low_coverage_warns() -> None:
    world = FakeWorld(length=200)
    explorer = RandomWalkExplorer(RandomWalkConfig(steps=400, restart_every=None, max_hold=3))
    with pytest.warns(LowCoverageWarning, match="covered"):
        plain = explorer.explore(world, RecordingLearner(world), np.random.default_rng(1))
    assert (
        plain.coverage < 0.3 and len(plain.warnings) == 1 and "restart_every" in plain.warnings[0]
    )
    restarting = RandomWalkExplorer(
        RandomWalkConfig(steps=400, restart_every=5, max_hold=3, min_coverage=0.5)
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error", LowCoverageWarning)
        report = restarting.explore(world, RecordingLearner(world), np.random.default_rng(1))
    assert report.coverage > 0.5 and report.warnings == ()
    assert report.coverage == world.coverage(restarting.positions)


def test_actions_are_held() -> None:
    def mean_run(max_hold: int) -> float:
        _, world, _, _ = walk(steps=4000, max_hold=max_hold, new_action_on_collision=False)
        actions = np.array(world.actions)  # type: ignore[union-attr]
        return len(actions) / (1 + np.count_nonzero(np.diff(actions)))

    # hold 1: a run ends unless the next draw repeats the action (4 actions): mean 4/3
    assert mean_run(1) == pytest.approx(4 / 3, rel=0.1)
    # hold uniform in 1..20, mean 10.5, runs merge a quarter of the time: mean ~14
    assert 11 < mean_run(20) < 17


def test_collisions_are_counted_and_end_the_held_action() -> None:
    world = RecordingWorld(length=3)
    report, _, _, _ = walk(world, steps=2000, max_hold=40, restart_every=None)
    assert report.collisions > 0
    assert report.collisions == sum(1 for _ in _collisions(world))
    pushing = RecordingWorld(length=3)
    stubborn, _, _, _ = walk(pushing, steps=2000, max_hold=40, new_action_on_collision=False)
    assert stubborn.collisions > report.collisions


def _collisions(world: RecordingWorld) -> list[int]:
    """Replay the recorded actions from x = 0 (no restarts) and list the colliding steps."""
    x, hits = 0.0, []
    for step, action in enumerate(world.actions):
        moved = x + (1.0 if action == 0 else -1.0 if action == 1 else 0.0)
        if 0.0 <= moved <= world.length:
            x = moved
        else:
            hits.append(step)
    return hits


def test_the_walk_is_determined_by_the_seed() -> None:
    a = walk(seed=3, steps=500, restart_every=50)
    b = walk(seed=3, steps=500, restart_every=50)
    c = walk(seed=4, steps=500, restart_every=50)
    assert a[0] == b[0]
    np.testing.assert_array_equal(a[3].positions, b[3].positions)
    assert not np.array_equal(a[3].positions, c[3].positions)


def test_batch_size_does_not_change_what_a_real_learner_learns() -> None:
    registry = sopta.get_registry()
    gng_config = registry.get("feature_learner", "gng").spec.config_model(
        max_nodes=8, insertion_interval=20
    )
    results = []
    for batch_size in (1, 7, 1000):
        world = FakeWorld(length=20)
        learner = registry.build(
            "feature_learner", gng_config, sopta.BuildContext(observation_size=8)
        )
        explorer = RandomWalkExplorer(RandomWalkConfig(steps=600, batch_size=batch_size))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", LowCoverageWarning)
            explorer.explore(world, learner, np.random.default_rng(0))
        results.append(np.array(learner.prototypes))
    assert all(np.array_equal(results[0], r) for r in results[1:])


def test_a_learner_of_the_wrong_size_is_refused() -> None:
    world = FakeWorld()
    learner = FakeFeatureLearner(np.zeros((3, 5)))
    explorer = RandomWalkExplorer(RandomWalkConfig(steps=10))
    with pytest.raises(sopta.SoptaError, match=r"5-d inputs.*gives 8"):
        explorer.explore(world, learner, np.random.default_rng(0))


@pytest.mark.parametrize(
    "values",
    [
        {"steps": 0},
        {"max_hold": 0},
        {"restart_every": 0},
        {"min_coverage": 1.5},
        {"start": "corner"},
        {"restarts": 3},
    ],
)
def test_bad_config_values_are_refused(values: dict[str, object]) -> None:
    with pytest.raises(ValidationError):
        RandomWalkConfig(**values)  # type: ignore[arg-type]


def test_registered() -> None:
    registry = sopta.get_registry()
    explorer = registry.build("explorer", RandomWalkConfig(steps=3))
    assert isinstance(explorer, RandomWalkExplorer)


# -- the real T-maze -------------------------------------------------------------------------
def tmaze() -> sopta.World:
    registry = sopta.get_registry()
    if "laser_maze" not in registry.components("world"):
        pytest.skip("the laser_maze world plugin is not available yet")
    config = registry.get("world", "laser_maze").spec.config_model(map="tmaze")
    return registry.build("world", config)  # type: ignore[no-any-return]


def test_in_the_tmaze_restarts_cover_the_maze() -> None:
    """Measured: 50,000 steps with restarts every 500 cover >= 98% of the T-maze's free area;
    without restarts 72-96% (seeds 0-7; one of them never left the top corridor).
    Command: docs/features.md, "Exploration and coverage"."""
    world = tmaze()
    plain, restarting = [], []
    for seed in range(3):
        for every, results in ((None, plain), (500, restarting)):
            explorer = RandomWalkExplorer(RandomWalkConfig(steps=50_000, restart_every=every))
            learner = FakeFeatureLearner(np.zeros((1, world.observation_size)))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", LowCoverageWarning)
                results.append(explorer.explore(world, learner, np.random.default_rng(seed)))
    assert all(r.coverage >= 0.95 and r.warnings == () for r in restarting)
    assert all(r.restarts == 99 for r in restarting)
    assert np.mean([r.coverage for r in plain]) < np.mean([r.coverage for r in restarting])


def test_in_the_tmaze_a_short_plain_walk_warns() -> None:
    world = tmaze()
    explorer = RandomWalkExplorer(RandomWalkConfig(steps=3000, restart_every=None))
    learner = FakeFeatureLearner(np.zeros((1, world.observation_size)))
    with pytest.warns(LowCoverageWarning):
        report = explorer.explore(world, learner, np.random.default_rng(0))
    assert report.coverage < 0.5 and report.warnings
    assert explorer.positions[:, 1].min() > 3.0  # still in the top corridor (y in 4..6)


def test_the_learner_may_keep_the_batches_it_was_given() -> None:
    class Keeper(FakeFeatureLearner):
        def __init__(self) -> None:
            super().__init__(np.zeros((1, 8)))
            self.kept: list[np.ndarray] = []

        def partial_fit(self, samples: np.ndarray) -> None:
            self.kept.append(samples)  # no copy

    world = FakeWorld(length=30)
    keeper = Keeper()
    explorer = RandomWalkExplorer(RandomWalkConfig(steps=300, batch_size=16, min_coverage=0.0))
    explorer.explore(world, keeper, np.random.default_rng(0))
    expected = [world.sensor.sense(np.array([x, 0.0, 0.0])) for x in explorer.positions[:, 0]]
    np.testing.assert_array_equal(np.concatenate(keeper.kept), np.array(expected))
