"""Trajectory following and hill climbing terminate as the paper specifies."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

import sopta
import sopta_plugins.control_laws as control_laws_plugin
from sopta import ControlLawOption, FloatArray, OptionContext, State
from sopta.testing import FakeFeatureLearner, FakeWorld
from sopta_plugins.control_laws import (
    HillClimbing,
    HillClimbingConfig,
    TrajectoryFollowing,
    TrajectoryFollowingConfig,
)
from sopta_plugins.control_laws._laws import _climb_direction, activation_gradients

AHEAD, BACK, LEFT, RIGHT = 0, 1, 2, 3


def sense(world: FakeWorld, x: float) -> FloatArray:
    return world.sensor.sense(np.array([x, 0.0, 0.0]))


def context(world: FakeWorld, features: FakeFeatureLearner, x: float = 0.0) -> OptionContext:
    world.reset(np.random.default_rng(0))
    observation = world.place(np.array([x, 0.0, 0.0]))
    ctx = OptionContext(world, features, 1.0, observation, record=True)
    ctx.begin_option()
    return ctx


def tf(**config: object) -> TrajectoryFollowing:
    law = sopta.get_registry().build("control_law", TrajectoryFollowingConfig(**config))  # type: ignore[arg-type]
    assert isinstance(law, TrajectoryFollowing)
    return law


def hc(**config: object) -> HillClimbing:
    law = sopta.get_registry().build("control_law", HillClimbingConfig(**config))  # type: ignore[arg-type]
    assert isinstance(law, HillClimbing)
    return law


def two_units(world: FakeWorld) -> FakeFeatureLearner:
    """Unit 0 at x = 8 and unit 1 at x = 3: along the corridor the winners are
    0 0 1 1 1 0 0 0 0 0 0 (x = 0..10), and unit 0's activation has a local maximum at x = 2."""
    return FakeFeatureLearner(np.stack([sense(world, 8.0), sense(world, 3.0)]))


def position(ctx: OptionContext) -> float:
    return float(ctx.true_pose[0])


# -- trajectory following ------------------------------------------------------------------
@pytest.mark.parametrize("start", [0.0, 2.0, 4.0])
def test_tf_stops_on_the_first_step_with_a_new_winner(start: float) -> None:
    world = FakeWorld(length=10)
    features = FakeFeatureLearner.for_world(world, n_units=5)  # prototypes at 0, 2.5, 5, 7.5, 10
    winners = [features.winner(sense(world, x)) for x in range(11)]
    expected = next(x for x in range(int(start) + 1, 11) if winners[x] != winners[int(start)])
    ctx = context(world, features, start)
    tf().run(ctx, AHEAD)
    assert position(ctx) == expected
    assert ctx.steps == expected - start
    assert ctx.winner == winners[expected] != ctx.start_winner
    # every earlier step kept the start winner
    assert [features.winner(sense(world, p[0])) for p in ctx.trajectory[:-1]] == [  # type: ignore[index]
        winners[int(start)]
    ] * int(expected - start)


def test_tf_stops_on_a_collision_unless_configured_not_to() -> None:
    world = FakeWorld(length=10)
    features = FakeFeatureLearner.for_world(world, n_units=5)
    ctx = context(world, features)
    tf().run(ctx, BACK)  # x = 0: backing up leaves the corridor
    assert (ctx.steps, ctx.collisions, position(ctx)) == (1, 1, 0.0)

    ctx = context(world, features)
    tf(stop_on_collision=False, max_steps=7).run(ctx, BACK)
    assert (ctx.steps, ctx.collisions, position(ctx)) == (7, 7, 0.0)


def test_tf_stops_at_its_step_cap() -> None:
    world = FakeWorld(length=10)
    features = FakeFeatureLearner.for_world(world, n_units=2)  # winner changes only at x = 6
    ctx = context(world, features)
    tf(max_steps=3).run(ctx, AHEAD)
    assert (ctx.steps, position(ctx), ctx.winner) == (3, 3.0, ctx.start_winner)


def test_tf_stops_when_the_episode_ends() -> None:
    world = FakeWorld(length=10, goal=3)
    features = FakeFeatureLearner.for_world(world, n_units=2)
    ctx = context(world, features)
    tf().run(ctx, AHEAD)
    assert ctx.terminated and ctx.steps == 3 and ctx.winner == ctx.start_winner

    world = FakeWorld(length=10, max_steps=2)
    ctx = context(world, features)
    tf().run(ctx, AHEAD)
    assert ctx.truncated and ctx.steps == 2


# -- hill climbing -------------------------------------------------------------------------
def test_hc_climbs_to_the_winning_prototype_and_stops_there() -> None:
    world = FakeWorld(length=10)
    features = two_units(world)
    ctx = context(world, features, 5.0)  # unit 0 wins at x = 5 ...
    assert ctx.winner == 0
    hc().run(ctx, AHEAD)  # ... and its prototype is at x = 8
    assert position(ctx) == 8.0 and ctx.steps == 3
    assert features.activation(ctx.observation, 0) == 0.0
    # at the prototype every gradient is <= 0 (ahead/back < 0, turns = 0): it stays
    ctx.begin_option()
    hc().run(ctx, AHEAD)
    assert ctx.steps == 0


def test_hc_ends_at_a_local_maximum_of_the_final_winner() -> None:
    world = FakeWorld(length=10)
    features = FakeFeatureLearner.for_world(world, n_units=5)
    for start in range(11):
        ctx = context(world, features, float(start))
        hc().run(ctx, AHEAD)
        here = features.activation(ctx.observation, ctx.winner)
        for action in range(world.n_actions):
            assert features.activation(world.peek(action), ctx.winner) <= here


def test_hc_target_current_winner_vs_start_winner() -> None:
    world = FakeWorld(length=10)
    features = two_units(world)
    # from x = 0 unit 0 wins; climbing it leads to x = 2, where unit 1 takes over
    follow = context(world, features, 0.0)
    hc().run(follow, AHEAD)
    assert position(follow) == 3.0 and follow.winner == 1  # climbed unit 1 to its prototype
    fixed = context(world, features, 0.0)
    hc(target="start_winner").run(fixed, AHEAD)
    assert position(fixed) == 2.0  # local maximum of unit 0, although unit 1 wins there
    assert fixed.winner == 1


def test_hc_paper_rule_takes_flat_moves_until_its_cap() -> None:
    world = FakeWorld(length=10)
    features = two_units(world)
    ctx = context(world, features, 8.0)
    # turning leaves the corridor sensor unchanged: gradient exactly 0, not negative
    hc(stop_rule="negative", max_steps=9).run(ctx, AHEAD)
    assert ctx.steps == 9 and position(ctx) == 8.0
    assert ctx.true_pose[2] != 0.0  # it turned
    ctx.begin_option()
    hc(stop_rule="negative", tolerance=0.0, max_steps=9).run(ctx, AHEAD)
    assert ctx.steps == 9


def test_hc_tolerance_ignores_small_gains() -> None:
    world = FakeWorld(length=10)
    features = two_units(world)
    ctx = context(world, features, 5.0)
    gain = features.activation(world.peek(AHEAD), 0) - features.activation(ctx.observation, 0)
    assert gain > 0
    hc(tolerance=gain * 1.01).run(ctx, AHEAD)
    assert ctx.steps == 0


def test_hc_stops_when_the_episode_ends() -> None:
    world = FakeWorld(length=10, goal=7)
    features = two_units(world)
    ctx = context(world, features, 5.0)
    hc().run(ctx, AHEAD)
    assert ctx.terminated and position(ctx) == 7.0 and ctx.steps == 2


def test_hc_stops_at_its_cap() -> None:
    world = FakeWorld(length=10)
    features = two_units(world)
    ctx = context(world, features, 5.0)
    hc(max_steps=1).run(ctx, AHEAD)
    assert ctx.steps == 1 and position(ctx) == 6.0


class RepellingFeatures(FakeFeatureLearner):
    """A learner that redefines activation (+distance): climbing it drives *away* from w."""

    def activation(self, x: FloatArray, unit: int) -> float:
        return -super().activation(x, unit)


class SameActivation(FakeFeatureLearner):
    """Redefines activation with the interface's own formula: forces the generic path."""

    def activation(self, x: FloatArray, unit: int) -> float:
        return super().activation(x, unit)


def test_hc_honours_a_learners_own_activation() -> None:
    world = FakeWorld(length=10)
    prototypes = two_units(world).prototypes
    ctx = context(world, RepellingFeatures(prototypes), 5.0)
    hc(target="start_winner").run(ctx, AHEAD)
    # moved away from unit 0's prototype at x = 8, to the local maximum of the distance
    assert position(ctx) == 3.0

    for start in range(11):
        fast = context(world, FakeFeatureLearner(prototypes), float(start))
        hc().run(fast, AHEAD)
        fast_path = [p.tolist() for p in fast.trajectory]  # type: ignore[union-attr]
        generic = context(world, SameActivation(prototypes), float(start))
        hc().run(generic, AHEAD)
        assert [p.tolist() for p in generic.trajectory] == fast_path  # type: ignore[union-attr]


def test_numba_and_numpy_gradients_agree() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        rows, prototype = rng.random((5, 180)), rng.random(180)
        reference = activation_gradients(rows, prototype)
        best, gradient = _climb_direction(rows.copy(), prototype)
        assert best == int(np.argmax(reference))
        assert gradient == pytest.approx(float(reference.max()), abs=1e-12)


@pytest.mark.parametrize("target", ["current_winner", "start_winner"])
def test_numba_and_numpy_backends_climb_identically(target: str) -> None:
    world = FakeWorld(length=10, goal=11)
    for features in (two_units(world), FakeFeatureLearner.for_world(world, n_units=5)):
        for start in range(11):
            paths = []
            for accelerate in (True, False):
                ctx = context(world, features, float(start))
                hc(target=target, accelerate=accelerate).run(ctx, AHEAD)
                paths.append([p.tolist() for p in ctx.trajectory])  # type: ignore[union-attr]
            assert paths[0] == paths[1]


# -- the paper's options -------------------------------------------------------------------
def test_tf_then_hc_option_reaches_the_next_distinctive_state() -> None:
    world = FakeWorld(length=10, goal=11)  # no goal in the corridor
    features = two_units(world)
    option = ControlLawOption(AHEAD, "tf-ahead-then-hillclimb", [tf(), hc()])
    ctx = context(world, features, 8.0)  # at unit 0's prototype
    option.execute(ctx)
    # unit 0 wins up to the wall: TF-ahead runs into it, HC climbs back to unit 0's prototype
    assert position(ctx) == 8.0 and ctx.collisions == 1 and ctx.steps == 5
    ctx = context(world, features, 8.0)
    ControlLawOption(BACK, "tf-back-then-hillclimb", [tf(), hc()]).execute(ctx)
    # TF-back runs to x = 4 where unit 1 wins, HC climbs unit 1 to its prototype at x = 3
    assert position(ctx) == 3.0 and ctx.winner == 1 and ctx.steps == 5


def test_options_stop_inside_hc_when_the_goal_is_reached() -> None:
    world = FakeWorld(length=10, goal=4)
    features = FakeFeatureLearner(np.stack([sense(world, 0.0), sense(world, 6.0)]))
    ctx = context(world, features, 0.0)
    ControlLawOption(AHEAD, "tf-ahead-then-hillclimb", [tf(), hc()]).execute(ctx)
    assert ctx.terminated and position(ctx) == 4.0


# -- configuration -------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("model", "bad"),
    [
        (TrajectoryFollowingConfig, {"max_steps": 0}),
        (TrajectoryFollowingConfig, {"stop_on_colision": True}),
        (HillClimbingConfig, {"tolerance": -1.0}),
        (HillClimbingConfig, {"stop_rule": "positive"}),
        (HillClimbingConfig, {"target": "any"}),
        (HillClimbingConfig, {"mode": "oracle"}),
    ],
)
def test_bad_config_is_refused(model: type, bad: dict[str, object]) -> None:
    with pytest.raises(ValidationError):
        model(**bad)


def test_the_laws_are_registered_with_paper_defaults() -> None:
    laws = sopta.get_registry().components("control_law")
    assert {"trajectory_following", "hill_climbing", "learned_hill_climbing"} <= set(laws)
    assert HillClimbingConfig().mode == "lookahead"
    assert TrajectoryFollowingConfig().stop_on_collision is True
    assert HillClimbingConfig().stop_rule == "nonpositive"


def test_the_benchmark_runs_and_returns_sane_records() -> None:
    [bench] = control_laws_plugin.sopta_benchmarks()  # the plugin's own hook
    assert bench.name == "hill_climbing"
    record, *tmaze = bench.run(True)
    assert record.unit == "evaluations/s" and record.value > 0
    assert record.baseline == "numpy reference" and record.baseline_value
    # learned prediction beside lookahead, per decision and per whole climb (issue 11)
    assert [(r.unit, r.baseline) for r in tmaze] == [
        ("decisions/s", "lookahead (4 peeks + numba gradients)"),
        ("climbs/s", "hill_climbing (lookahead)"),
        ("climbs/s", "hill_climbing (lookahead)"),
    ]
    assert "learned" in tmaze[0].name and "learned" in tmaze[1].name
    assert "sampled" in tmaze[2].name
    for r in tmaze:
        assert r.value > 0 and r.baseline_value and r.ratio == r.value / r.baseline_value


# -- the real T-maze -----------------------------------------------------------------------
def laser_world() -> sopta.World:
    """The laser_maze world with its defaults (the paper's T-maze), through the registry."""
    registry = sopta.get_registry()
    if "laser_maze" not in registry.components("world"):
        pytest.skip("the laser_maze world is not registered")
    config = registry.get("world", "laser_maze").spec.config_model()
    world = registry.build("world", config, sopta.BuildContext(seed=0))
    assert isinstance(world, sopta.World)
    return world


def scan_prototypes(world: sopta.World, n_units: int = 40) -> FakeFeatureLearner:
    """A feature learner whose prototypes are real scans at random free poses."""
    rng = np.random.default_rng(0)
    return FakeFeatureLearner(
        np.stack([world.place(world.sample_free_pose(rng)) for _ in range(n_units)])
    )


def check_tf_then_hc_from_the_start(world: sopta.World) -> None:
    features = scan_prototypes(world)
    observation = world.reset(np.random.default_rng(0))
    ctx = OptionContext(world, features, 1.0, observation, record=True)
    ctx.begin_option()
    tf().run(ctx, AHEAD)
    assert 1 <= ctx.steps <= 500
    path = ctx.trajectory
    assert path is not None and len(path) == ctx.steps + 1
    # every step but the last kept the start winner; the last found a new one (or collided)
    winners = [features.winner(world.sensor.sense(pose)) for pose in path[1:]]
    assert set(winners[:-1]) <= {ctx.start_winner}
    assert winners[-1] != ctx.start_winner or ctx.collided or ctx.done
    tf_steps = ctx.steps
    hc().run(ctx, AHEAD)
    if not ctx.done:
        # a local maximum of the final winner's activation over the four primitives
        here = features.activation(ctx.observation, ctx.winner)
        for action in range(world.n_actions):
            assert features.activation(world.peek(action), ctx.winner) <= here
    assert ctx.steps >= tf_steps


def check_an_options_episode_with_sarsa(world: sopta.World) -> None:
    from sopta_plugins.sarsa_lambda import SarsaLambdaConfig

    features = scan_prototypes(world)
    options = [
        ControlLawOption(a, f"tf-{name}-then-hillclimb", [tf(), hc()])
        for a, name in enumerate(world.action_names)
    ]
    learner = sopta.get_registry().build(
        "learner",
        SarsaLambdaConfig(),
        sopta.BuildContext(seed=0, n_states=features.max_units, n_actions=len(options)),
    )
    empty = np.zeros(0)
    ctx = OptionContext(world, features, learner.gamma, world.reset(np.random.default_rng(1)))
    action = learner.begin_episode(State(ctx.winner, empty))
    decisions = 0
    while True:
        ctx.begin_option()
        options[action].execute(ctx)
        assert ctx.steps >= 1
        decisions += 1
        state = State(ctx.winner, empty)
        if ctx.done:
            learner.end_episode(ctx.reward, ctx.steps, state, terminated=ctx.terminated)
            break
        action = learner.step(ctx.reward, ctx.steps, state)
    assert ctx.episode_steps <= 2000 and decisions < ctx.episode_steps
    assert np.any(learner.q != 0.0)  # the terminal reward of Eq. 1 reached the table


def test_tf_then_hc_on_the_real_tmaze() -> None:
    check_tf_then_hc_from_the_start(laser_world())


def test_an_options_episode_on_the_real_tmaze() -> None:
    check_an_options_episode_with_sarsa(laser_world())


@pytest.mark.parametrize("mode", ["lookahead", "sampled"])
@pytest.mark.parametrize("accelerate", [True, False], ids=["numba", "numpy"])
def test_forbid_inverse_never_takes_nor_looks_at_the_inverse_primitive(
    mode: str, accelerate: bool
) -> None:
    """At x = 6, past unit 1's prototype (x = 3), hill climbing climbs back towards it; bound
    to 'ahead' with forbid_inverse it may not take 'back' and, in lookahead mode, looks at the
    three other primitives only."""
    world = FakeWorld(length=10)
    features = two_units(world)
    ctx = context(world, features, x=4.0)
    hc(mode=mode, accelerate=accelerate).run(ctx, AHEAD)
    assert position(ctx) == 3.0  # climbed back to unit 1's prototype
    ctx = context(world, features, x=4.0)
    hc(mode=mode, accelerate=accelerate, forbid_inverse=True).run(ctx, AHEAD)
    assert position(ctx) == 4.0  # 'back' was the only improving move, and it is forbidden
    if mode == "lookahead":
        assert ctx.peeks == 3  # one look at ahead, left and right; none at back
    ctx = context(world, features, x=4.0)
    hc(mode=mode, accelerate=accelerate, forbid_inverse=True).run(ctx, BACK)
    assert position(ctx) == 3.0  # bound to 'back', the inverse is 'ahead': back is allowed
