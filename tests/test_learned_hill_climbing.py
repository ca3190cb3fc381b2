"""Hill climbing without an oracle: peeks counted, sampled gradients, learned gradients."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

import sopta
from sopta import (
    ControlLawOption,
    FloatArray,
    OptionContext,
    PrimitiveTransitions,
    TransitionRecorder,
)
from sopta._runtime.agent import Agent, run_episode
from sopta.testing import FakeFeatureLearner, FakeLearner, FakeWorld
from sopta_plugins.control_laws import (
    HillClimbing,
    HillClimbingConfig,
    LearnedHillClimbing,
    LearnedHillClimbingConfig,
    RidgeGradientPredictor,
    TrajectoryFollowing,
)

AHEAD, BACK, LEFT, RIGHT = 0, 1, 2, 3
REPO = Path(__file__).resolve().parents[1]


class NoPeekWorld(FakeWorld):
    """A corridor whose lookahead fails the test: a law that peeks cannot pass here."""

    def peek(self, action: int) -> FloatArray:
        raise AssertionError("the simulator's lookahead was called")


def sense(world: FakeWorld, x: float) -> FloatArray:
    return world.sensor.sense(np.array([x, 0.0, 0.0]))


def context(world: FakeWorld, features: sopta.FeatureLearner, x: float) -> OptionContext:
    world.reset(np.random.default_rng(0))
    ctx = OptionContext(world, features, 1.0, world.place(np.array([x, 0.0, 0.0])), record=True)
    ctx.begin_option()
    return ctx


def two_units(world: FakeWorld) -> FakeFeatureLearner:
    """Unit 0 at x = 8, unit 1 at x = 3 (as in test_control_laws)."""
    return FakeFeatureLearner(np.stack([sense(world, 8.0), sense(world, 3.0)]))


def corridor_walk(world: FakeWorld, steps: int = 3000, seed: int = 0) -> PrimitiveTransitions:
    """A random walk with all four primitives, recorded through the core's recorder."""
    recorder = TransitionRecorder()
    walked = recorder.wrap(world)
    rng = np.random.default_rng(seed)
    walked.reset(rng)
    walked.place(np.array([float(rng.integers(0, world.length + 1)), 0.0, 0.0]))
    for action in rng.integers(0, 4, size=steps):
        walked.move(int(action))
    return recorder.transitions()


def fitted_law(
    world: FakeWorld, features: sopta.FeatureLearner, **config: object
) -> LearnedHillClimbing:
    law = sopta.get_registry().build("control_law", LearnedHillClimbingConfig(**config))  # type: ignore[arg-type]
    assert isinstance(law, LearnedHillClimbing)
    law.fit(corridor_walk(world), features, np.random.default_rng(0))
    return law


# -- peeks are counted --------------------------------------------------------------------
def test_lookahead_peeks_are_counted_per_option_and_per_episode() -> None:
    world = FakeWorld(length=10)
    features = two_units(world)
    ctx = context(world, features, 5.0)
    HillClimbing().run(ctx, AHEAD)
    # 3 climbing moves (x = 5 -> 8), and 4 lookaheads before each move and before the stop
    assert ctx.steps == 3 and ctx.peeks == 4 * (3 + 1) and ctx.episode_peeks == 16
    ctx.begin_option()
    assert ctx.peeks == 0 and ctx.episode_peeks == 16
    HillClimbing().run(ctx, AHEAD)  # at the maximum: one round of lookahead, no move
    assert ctx.peeks == 4 and ctx.episode_peeks == 20


def test_the_episode_record_carries_the_peeks() -> None:
    world = FakeWorld(length=10, goal=11, max_steps=30)
    features = two_units(world)
    option = ControlLawOption(
        BACK, "tf-back-then-hillclimb", [TrajectoryFollowing(), HillClimbing()]
    )
    counted: list[int] = []

    class Counting(FakeWorld):
        def peek(self, action: int) -> FloatArray:
            counted.append(action)
            return super().peek(action)

    world = Counting(length=10, goal=11, max_steps=30)
    agent = Agent(world, features, FakeLearner(0), [option])
    record = run_episode(agent, np.random.default_rng(0))
    assert record.peeks == len(counted) > 0
    assert record.row()["peeks"] == record.peeks


# -- sampled gradients ---------------------------------------------------------------------
def test_sampled_mode_climbs_like_lookahead_and_pays_the_steps() -> None:
    world = FakeWorld(length=10, goal=11)
    features = two_units(world)
    for start in range(11):
        look = context(world, features, float(start))
        HillClimbing().run(look, AHEAD)
        moves = look.steps
        ctx = context(world, features, float(start))
        HillClimbing(mode="sampled").run(ctx, AHEAD)
        assert ctx.peeks == 0
        assert world.pose.tolist() == look.true_pose.tolist() or np.allclose(
            world.pose,
            [float(look.trajectory[-1][0]), 0, 0],  # type: ignore[index]
        )
        # each of the (moves + 1) rounds tries the 4 primitives and undoes each that moved;
        # a try that collides is not undone (the robot did not move) and costs -5
        path = [p[0] for p in look.trajectory]  # type: ignore[union-attr]
        expected_steps = moves
        expected_collisions = 0
        for x in path:
            for action in range(4):
                collides = (action == AHEAD and x == 10) or (action == BACK and x == 0)
                expected_steps += 1 if collides else 2
                expected_collisions += collides
        assert ctx.steps == expected_steps
        assert ctx.collisions == expected_collisions
        assert ctx.reward == -5.0 * expected_collisions
        # the moves of the climb are the lookahead's, between the sampling steps
        assert features.winner(ctx.observation) == look.winner


def test_sampled_mode_stops_when_the_goal_is_reached_while_sampling() -> None:
    world = FakeWorld(length=10, goal=6)
    features = two_units(world)
    ctx = context(world, features, 5.0)
    HillClimbing(mode="sampled").run(ctx, AHEAD)
    # the first sample (ahead, x = 6) reaches the goal: the episode ends there
    assert ctx.terminated and ctx.steps == 1 and world.pose[0] == 6.0


def test_sampled_mode_needs_inverse_actions() -> None:
    class Irreversible(FakeWorld):
        def inverse_action(self, action: int) -> int | None:
            return None

    world = Irreversible(length=10)
    ctx = context(world, two_units(world), 5.0)
    with pytest.raises(sopta.SoptaError, match="inverse"):
        HillClimbing(mode="sampled").run(ctx, AHEAD)


def test_sampled_mode_is_a_config_choice() -> None:
    law = sopta.get_registry().build("control_law", HillClimbingConfig(mode="sampled"))
    assert isinstance(law, HillClimbing) and law.mode == "sampled"
    with pytest.raises(ValidationError):
        HillClimbingConfig(mode="oracle")  # type: ignore[arg-type]


# -- the predictor -------------------------------------------------------------------------
def linear_problem(
    n: int = 2000, dim: int = 6, seed: int = 0
) -> tuple[PrimitiveTransitions, list[FloatArray], list[FloatArray]]:
    """x' = x + x A_a + b_a exactly, for 4 actions with known A_a, b_a."""
    rng = np.random.default_rng(seed)
    maps = [rng.normal(0.0, 0.3, (dim, dim)) for _ in range(4)]
    biases = [rng.normal(0.0, 1.0, dim) for _ in range(4)]
    x = rng.normal(0.0, 1.0, (n, dim))
    actions = rng.integers(0, 4, size=n)
    x_next = np.stack([x[i] + x[i] @ maps[a] + biases[a] for i, a in enumerate(actions)])
    return PrimitiveTransitions(x, actions, x_next, np.zeros(n, dtype=bool), 4), maps, biases


def test_the_sensation_model_recovers_known_linear_dynamics() -> None:
    transitions, maps, biases = linear_problem()
    rng = np.random.default_rng(1)
    features = FakeFeatureLearner(rng.normal(0.0, 1.0, (5, 6)))
    predictor = RidgeGradientPredictor("sensation", ridge=0.0, accelerate=False)
    report = predictor.fit(transitions, features, 4, holdout=0.25)
    assert predictor.weights is not None
    for a in range(4):
        np.testing.assert_allclose(predictor.weights[a, :-1], maps[a], atol=1e-9)
        np.testing.assert_allclose(predictor.weights[a, -1], biases[a], atol=1e-9)
    assert report["train"] == 1500 and report["heldout"] == 500
    assert report["winner_gain_rmse"] < 1e-9 and report["winner_gain_r2"] > 1 - 1e-12
    assert report["sensation_change_rmse"] < 1e-9
    # the gains are then the exact activation changes, for any unit
    x = rng.normal(0.0, 1.0, 6)
    for unit in range(5):
        w = features.prototypes[unit]
        exact = [
            np.linalg.norm(x - w) - np.linalg.norm(x + x @ maps[a] + biases[a] - w)
            for a in range(4)
        ]
        np.testing.assert_allclose(predictor.gains(x, unit, features.prototypes), exact, atol=1e-9)


def test_the_float32_kernel_agrees_with_the_numpy_reference() -> None:
    rng = np.random.default_rng(3)
    dim = 180  # the laser's size: the kernel's sums run over 180 readings
    x = rng.uniform(0.0, 8.0, (3000, dim))
    actions = rng.integers(0, 4, size=3000)
    x_next = np.clip(x + rng.normal(0.0, 0.1, x.shape), 0.0, 8.0)
    transitions = PrimitiveTransitions(x, actions, x_next, np.zeros(3000, bool), 4)
    features = FakeFeatureLearner(rng.uniform(0.0, 8.0, (10, dim)))
    fast = RidgeGradientPredictor("sensation", accelerate=True)
    fast.fit(transitions, features, 4, holdout=0.2)
    reference = RidgeGradientPredictor("sensation", accelerate=False)
    reference.fit(transitions, features, 4, holdout=0.2)
    for i in range(50):
        unit = i % 10
        np.testing.assert_allclose(
            fast.gains(x[i], unit, features.prototypes),
            reference.gains(x[i], unit, features.prototypes),
            rtol=1e-4,
            atol=1e-4,
        )


SHIFTS = np.array([0.5, -0.5, 0.1, -0.2])


def shifted_line() -> tuple[FloatArray, PrimitiveTransitions, FakeFeatureLearner]:
    """1-d sensations in [10, 20], all above the prototypes 0, 1, 2, and primitive ``a`` shifts
    the sensation by ``SHIFTS[a]``: every unit's activation changes by exactly ``-SHIFTS[a]``."""
    rng = np.random.default_rng(0)
    x = rng.uniform(10.0, 20.0, (800, 1))
    actions = rng.integers(0, 4, size=800)
    transitions = PrimitiveTransitions(
        x, actions, x + SHIFTS[actions, None], np.zeros(800, bool), 4
    )
    return SHIFTS, transitions, FakeFeatureLearner(np.array([[0.0], [1.0], [2.0]]))


def test_the_activation_model_recovers_a_known_answer() -> None:
    # 1-d sensations above every prototype: a_j(x) = -(x - w_j), so a shift by c_a changes
    # every unit's activation by exactly -c_a
    shifts, transitions, features = shifted_line()
    predictor = RidgeGradientPredictor("activation", ridge=0.0)
    report = predictor.fit(transitions, features, 4, holdout=0.2)
    for unit in range(3):
        np.testing.assert_allclose(
            predictor.gains(np.array([15.0]), unit, features.prototypes), -shifts, atol=1e-9
        )
    assert report["winner_gain_rmse"] < 1e-9


def test_the_ridge_penalty_shrinks_towards_zero() -> None:
    transitions, _, _ = linear_problem()
    features = FakeFeatureLearner(np.zeros((2, 6)))
    norms = []
    for ridge in (0.0, 1.0, 100.0):
        predictor = RidgeGradientPredictor("sensation", ridge=ridge)
        predictor.fit(transitions, features, 4, holdout=0.2)
        assert predictor.weights is not None
        norms.append(float(np.linalg.norm(predictor.weights[:, :-1])))
    assert norms[0] > norms[1] > norms[2]


def test_a_walk_that_never_took_a_primitive_is_refused() -> None:
    transitions, _, _ = linear_problem()
    only_three = PrimitiveTransitions(
        transitions.observations,
        np.minimum(transitions.actions, 2),
        transitions.next_observations,
        transitions.collided,
        4,
    )
    with pytest.raises(sopta.SoptaError, match="never took"):
        RidgeGradientPredictor().fit(only_three, FakeFeatureLearner(np.zeros((2, 6))), 4, 0.2)


# -- the learned law -----------------------------------------------------------------------
def test_learned_hill_climbing_never_peeks_and_climbs_to_the_prototype() -> None:
    world = NoPeekWorld(length=10)
    features = two_units(world)
    law = fitted_law(world, features)
    for start, end in ((5.0, 8.0), (10.0, 8.0), (4.0, 3.0)):
        ctx = context(world, features, start)
        law.run(ctx, AHEAD)
        assert world.pose[0] == end and ctx.peeks == 0 and ctx.episode_peeks == 0
    # the world really refuses lookahead: the lookahead law fails here
    with pytest.raises(AssertionError, match="lookahead"):
        HillClimbing().run(context(world, features, 5.0), AHEAD)


class EncodedLearner(FakeFeatureLearner):
    """A learner that measures distance in its own space (as the laplacian features do): its
    activation is ``-||encode(x) - c_i||`` with codes that are not its prototypes (the views
    it shows in pictures)."""

    def __init__(self, prototypes: FloatArray, codes: FloatArray, scale: float = 2.0) -> None:
        super().__init__(prototypes)
        self._codes = np.array(codes, dtype=np.float64)
        self.scale = scale

    def encode(self, samples: FloatArray) -> FloatArray:
        return np.array(samples, dtype=np.float64) * self.scale  # a space of its own

    @property
    def unit_codes(self) -> FloatArray:
        return self._codes

    def activations(self, x: FloatArray) -> FloatArray:
        return -np.linalg.norm(self.encode(x[None, :])[0] - self._codes, axis=1)

    def activation(self, x: FloatArray, unit: int) -> float:
        return float(self.activations(x)[unit])

    def winner(self, x: FloatArray) -> int:
        return int(np.argmax(self.activations(x)))

    def winners(self, samples: FloatArray) -> sopta.IntArray:
        return np.array([self.winner(x) for x in samples], dtype=np.int64)


@pytest.mark.parametrize("predicts", ["sensation", "activation"])
def test_learned_hill_climbing_climbs_the_learners_own_activation(predicts: str) -> None:
    # prototypes (views) at x = 8 and 3, but the learner's activation peaks at x = 6 and 1:
    # the climb ends where the learner's activation does, not at the prototypes
    world = NoPeekWorld(length=10)
    codes = 2.0 * np.stack([sense(world, 6.0), sense(world, 1.0)])
    features = EncodedLearner(two_units(world).prototypes, codes)
    law = fitted_law(world, features, model={"predicts": predicts})
    for start, end in ((5.0, 6.0), (8.0, 6.0), (3.0, 1.0)):
        ctx = context(world, features, start)
        law.run(ctx, AHEAD)
        assert world.pose[0] == end, (start, world.pose[0])


def test_the_kernel_climbs_what_the_learners_activation_climbs() -> None:
    # for a learner in the sensation's own space the compiled kernel over the prototypes and
    # the learner's activation() are the same climb, move for move
    world = NoPeekWorld(length=30)
    plain = FakeFeatureLearner.for_world(FakeWorld(length=30), 8)
    # the same activation, asked through activation() (the class has its own encode)
    wrapped = EncodedLearner(plain.prototypes, plain.prototypes, scale=1.0)
    paths = []
    for features in (plain, wrapped):
        law = fitted_law(world, features)
        ends = []
        for start in np.arange(0.0, 31.0, 1.5):
            ctx = context(world, features, float(start))
            law.run(ctx, AHEAD)
            ends.append(np.array(ctx.trajectory))
        paths.append(ends)
    assert all(np.array_equal(a, b) for a, b in zip(*paths, strict=True))


def test_an_options_episode_with_learned_hill_climbing_logs_zero_peeks() -> None:
    world = NoPeekWorld(length=10, goal=11, max_steps=60)
    features = two_units(world)
    law = fitted_law(world, features)
    options = [
        ControlLawOption(a, f"tf-{name}", [TrajectoryFollowing(), law])
        for a, name in enumerate(world.action_names)
    ]
    agent = Agent(world, features, FakeLearner(BACK), options)
    record = run_episode(agent, np.random.default_rng(0))
    assert record.steps > 0 and record.peeks == 0


def scripted(
    world: FakeWorld, features: FakeFeatureLearner, gains: list[float], on_drop: str
) -> LearnedHillClimbing:
    """A fitted activation-model law whose predictions are overwritten: the gain of primitive
    ``a`` is ``gains[a]`` for every unit, from everywhere, whatever the primitive really does."""
    law = fitted_law(world, features, model={"predicts": "activation"}, on_drop=on_drop)
    weights = law.predictor.weights
    assert weights is not None
    weights[:] = 0.0
    weights[:, -1, :] = np.asarray(gains)[:, None]
    law.predictor._prepare()
    return law


def test_a_wrong_prediction_is_undone_or_stops_the_climb() -> None:
    world = FakeWorld(length=10, goal=11)
    features = two_units(world)  # unit 0 (prototype at x = 8) wins at x = 9
    law = scripted(world, features, [1.0, -1.0, -1.0, -1.0], "undo")
    ctx = context(world, features, 9.0)
    law.run(ctx, AHEAD)
    assert ctx.steps == 2 and world.pose[0] == 9.0  # ahead to 10: worse, back, stop

    law = scripted(world, features, [1.0, -1.0, -1.0, -1.0], "stop")
    ctx = context(world, features, 9.0)
    law.run(ctx, AHEAD)
    assert ctx.steps == 1 and world.pose[0] == 10.0

    law = scripted(world, features, [2.0, 1.0, -1.0, -1.0], "retry")
    ctx = context(world, features, 9.0)
    law.run(ctx, AHEAD)
    # 9 -> 10 worse, undone; the next-best 'back' reaches the prototype at 8; from there
    # ahead and back are each tried, found worse and undone
    assert world.pose[0] == 8.0 and ctx.steps == 2 + 1 + 2 + 2 and ctx.peeks == 0


def test_retry_reaches_the_prototype_despite_a_misleading_prediction() -> None:
    world = FakeWorld(length=10, goal=11)
    features = two_units(world)
    law = scripted(world, features, [1.0, 2.0, -1.0, -1.0], "retry")
    ctx = context(world, features, 5.0)  # unit 0 wins; its prototype is ahead, at x = 8
    law.run(ctx, AHEAD)
    assert world.pose[0] == 8.0 and ctx.peeks == 0


def test_a_move_that_collides_is_not_repeated_from_the_same_place() -> None:
    world = FakeWorld(length=10, goal=11)
    features = two_units(world)
    law = scripted(world, features, [2.0, 1.0, -1.0, -1.0], "retry")
    ctx = context(world, features, 10.0)  # at the wall, ahead looks best
    law.run(ctx, AHEAD)
    assert ctx.collisions == 1 and world.pose[0] == 8.0


def test_an_unfitted_law_says_so() -> None:
    world = FakeWorld(length=10)
    ctx = context(world, two_units(world), 5.0)
    with pytest.raises(sopta.SoptaError, match="not fitted"):
        LearnedHillClimbing().run(ctx, AHEAD)


@pytest.mark.parametrize("predicts", ["sensation", "activation", "value"])
def test_save_and_load_round_trip(tmp_path: Path, predicts: str) -> None:
    world = FakeWorld(length=10)
    features = two_units(world)
    law = fitted_law(world, features, model={"predicts": predicts})
    path = tmp_path / "law.npz"
    law.save(path)
    loaded = LearnedHillClimbing(predicts=predicts)
    loaded.load(path)
    for x in range(11):
        for unit in range(2):
            np.testing.assert_array_equal(
                loaded.predictor.gains(sense(world, x), unit, features.prototypes),
                law.predictor.gains(sense(world, x), unit, features.prototypes),
            )
    # the loaded law climbs exactly like the fitted one
    paths = []
    for climber in (law, loaded):
        ctx = context(world, features, 5.0)
        climber.run(ctx, AHEAD)
        paths.append([p.tolist() for p in ctx.trajectory])  # type: ignore[union-attr]
    assert paths[0] == paths[1]


def test_foreign_and_corrupted_files_are_refused(tmp_path: Path) -> None:
    world = FakeWorld(length=10)
    features = two_units(world)
    law = fitted_law(world, features)
    path = tmp_path / "law.npz"
    law.save(path)
    with pytest.raises(sopta.SoptaError, match="predicts"):
        LearnedHillClimbing(predicts="activation").load(path)
    features.save(tmp_path / "features.npz")
    with pytest.raises(sopta.SoptaError, match="feature_learner"):
        LearnedHillClimbing().load(tmp_path / "features.npz")
    bad = tmp_path / "nan.npz"
    weights = law.predictor.weights.copy()  # type: ignore[union-attr]
    weights[0, 0, 0] = np.nan
    sopta.save_state(
        bad,
        kind="control_law",
        name="learned_hill_climbing",
        arrays={"weights": weights},
        meta=law.predictor.meta(),
    )
    with pytest.raises(sopta.SoptaError, match="finite"):
        LearnedHillClimbing().load(bad)
    torn = tmp_path / "torn.npz"
    torn.write_bytes(path.read_bytes()[:100])
    with pytest.raises(sopta.SoptaError):
        LearnedHillClimbing().load(torn)
    with pytest.raises(sopta.SoptaError, match="no such file"):
        LearnedHillClimbing().load(tmp_path / "missing.npz")


@pytest.mark.parametrize(
    "bad",
    [
        {"holdout": 1.0},
        {"on_drop": "ignore"},
        {"model": {"ridge": -1.0}},
        {"model": {"type": "mlp"}},
        {"max_transitions": 0},
        {"tolerance": -0.1},
    ],
)
def test_bad_learned_config_is_refused(bad: dict[str, object]) -> None:
    with pytest.raises(ValidationError):
        LearnedHillClimbingConfig(**bad)  # type: ignore[arg-type]


# -- recording the walk --------------------------------------------------------------------
def test_the_recorder_notes_every_move_and_no_teleport() -> None:
    world = FakeWorld(length=10)
    recorder = TransitionRecorder()
    walked = recorder.wrap(world)
    rng = np.random.default_rng(0)
    walked.reset(rng)
    walked.move(AHEAD)
    walked.move(AHEAD)
    walked.place(np.array([5.0, 0.0, 0.0]))
    walked.move(BACK)
    t = recorder.transitions()
    assert len(t) == 3 and t.n_actions == 4
    assert t.actions.tolist() == [AHEAD, AHEAD, BACK]
    np.testing.assert_array_equal(t.observations[1], sense(world, 1.0))
    np.testing.assert_array_equal(t.next_observations[1], sense(world, 2.0))
    # after the teleport the transition starts at the placed pose, not at x = 2
    np.testing.assert_array_equal(t.observations[2], sense(world, 5.0))
    np.testing.assert_array_equal(t.next_observations[2], sense(world, 4.0))
    capped = TransitionRecorder(capacity=2)
    walked = capped.wrap(world)
    walked.reset(rng)
    for _ in range(5):
        walked.move(AHEAD)
    assert len(capped.transitions()) == 2


@pytest.mark.filterwarnings("ignore:random_walk. exploration covered")
def test_recording_the_walk_does_not_change_it() -> None:
    from sopta._config.models import build_models
    from sopta._experiment.assembly import learn_features

    registry = sopta.get_registry()
    agent = build_models(registry).agent.model_validate(
        {
            "world": {"type": "laser_maze"},
            "explorer": {"type": "random_walk", "steps": 600, "restart_every": 200},
            "feature_learner": {"type": "gng", "max_nodes": 8, "insertion_interval": 50},
            "actions": {"type": "options"},
            "learner": {"type": "sarsa_lambda"},
        }
    )
    plain, _ = learn_features(agent, registry, REPO, seed=3)
    recorder = TransitionRecorder()
    recorded, report = learn_features(agent, registry, REPO, seed=3, recorder=recorder)
    np.testing.assert_array_equal(plain.prototypes, recorded.prototypes)
    transitions = recorder.transitions()
    assert len(transitions) == report.steps == 600
    assert transitions.collided.sum() == report.collisions


# -- the noise ablation, end to end ---------------------------------------------------------
@pytest.mark.filterwarnings("ignore:random_walk. exploration covered")
def test_the_noise_ablation_validates_and_runs_at_a_tiny_budget(tmp_path: Path) -> None:
    from sopta._config.models import load_experiment
    from sopta._experiment.driver import run_experiment
    from sopta._experiment.store import ResultsStore, read_json
    from sopta.testing import FakeRunner

    experiment = load_experiment(
        REPO / "configs" / "ablations" / "noise.yaml",
        ["runs=1", "episodes=2", "agent.explorer.steps=1000", "agent.world.max_steps=100"],
    )
    mode = {}
    for name, agent in experiment.conditions.items():
        if agent.actions.type == "primitive":
            continue
        hc = agent.actions.laws[-1]
        mode[name] = (getattr(hc, "mode", "learned"), agent.world.laser.noise_std)
    assert sorted(mode.values()) == sorted(
        (m, noise) for m in ("lookahead", "sampled", "learned") for noise in (0.0, 0.02, 0.05)
    )
    summary = run_experiment(experiment, tmp_path / "out", quiet=True, runner=FakeRunner())
    store = ResultsStore(tmp_path / "out")
    for name, (how, _) in mode.items():
        peeks = summary["conditions"][name]["peeks_per_episode"]
        log = store.read_episodes(name, 0)
        assert peeks == pytest.approx(float(log["peeks"].mean()))
        assert (peeks > 0) == (how == "lookahead"), name
        result = read_json(store.result_file(name, 0))
        if how != "lookahead":
            assert result["greedy"]["peeks"] == 0
        fits = result["control_law_fits"]
        if how == "learned":
            [fit] = fits.values()  # the fit report, copied from the feature set's
            assert fit["law"] == "learned_hill_climbing" and fit["heldout"] > 0
            assert np.isfinite(fit["winner_gain_rmse"]) and fit["fit_wall_s"] > 0
        else:
            assert fits == {}
    # the fitted laws lie beside the features, one per noise level (three feature sets)
    assert len(list((tmp_path / "out" / "features").glob("*/set-0.law-*.npz"))) == 3
    reports = list((tmp_path / "out" / "features").glob("*/set-0.json"))
    fits = [json.loads(r.read_text())["control_law_fits"] for r in reports]
    assert sum(len(f) for f in fits) == 3


def test_the_value_model_is_fitted_q_iteration_with_a_known_answer() -> None:
    # the 1-d problem of the activation test: every unit's reward for primitive a is r_a =
    # -shift_a from everywhere, so Q^0 = r and Q^k = r + gamma max(0, max_b Q^(k-1)_b)
    shifts, transitions, features = shifted_line()
    gamma, iterations = 0.5, 3
    predictor = RidgeGradientPredictor("value", ridge=0.0, gamma=gamma, iterations=iterations)
    report = predictor.fit(transitions, features, 4, holdout=0.2)
    value = 0.5 * sum(gamma**i for i in range(iterations))  # max(0, max_b Q^(K-1)_b)
    for unit in range(3):
        np.testing.assert_allclose(
            predictor.gains(np.array([15.0]), unit, features.prototypes),
            -shifts + gamma * value,
            atol=1e-9,
        )
    # held out: Q^K - (r + gamma V^K) = gamma (V^(K-1) - V^K) = -0.5 gamma^(K+1) everywhere
    assert report["bellman_rmse"] == pytest.approx(0.5 * gamma ** (iterations + 1), abs=1e-9)


def test_forbid_inverse_keeps_the_learned_climb_from_undoing_trajectory_following() -> None:
    """From x = 4 the learned climb goes back to unit 1's prototype at x = 3; bound to 'ahead'
    with forbid_inverse it may not take 'back'."""
    world = NoPeekWorld(length=10)
    features = two_units(world)
    free = fitted_law(world, features)
    forbidding = fitted_law(world, features, forbid_inverse=True)
    ctx = context(world, features, 4.0)
    free.run(ctx, AHEAD)
    assert world.pose[0] == 3.0
    ctx = context(world, features, 4.0)
    forbidding.run(ctx, AHEAD)
    assert world.pose[0] == 4.0 and ctx.steps == 0
    ctx = context(world, features, 4.0)
    forbidding.run(ctx, BACK)  # bound to 'back', the inverse is 'ahead': back is allowed
    assert world.pose[0] == 3.0
