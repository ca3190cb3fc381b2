"""Compound hill climbing (issue 16, docs/places_control.md): known answers on a fake world,
both ways of measuring a move, and the conformance kit."""

from __future__ import annotations

import numpy as np
import pytest

import sopta
from sopta import FloatArray, OptionContext
from sopta.testing import FakeFeatureLearner, FakeWorld, check_control_law
from sopta_plugins.place_climbing import (
    CompoundHillClimbing,
    CompoundHillClimbingConfig,
    compound_distances,
    parse_move,
)

AHEAD, BACK, LEFT, RIGHT = 0, 1, 2, 3
NAMES = FakeWorld.action_names


def sense(world: FakeWorld, x: float) -> FloatArray:
    return world.sensor.sense(np.array([x, 0.0, 0.0]))


def law(**config: object) -> CompoundHillClimbing:
    built = sopta.get_registry().build("control_law", CompoundHillClimbingConfig(**config))  # type: ignore[arg-type]
    assert isinstance(built, CompoundHillClimbing)
    return built


def two_bumps() -> tuple[FakeWorld, FakeFeatureLearner]:
    """A 12-cell corridor (goal out of reach) and one unit w = s(2) + s(7): along x its
    activation is -1.64 -1.10 -0.98 -1.41 -1.49 -1.63 -1.15 -0.93 -1.33 ... (x = 0..8): a
    local maximum at x = 2 that no primitive and no pair of primitives leaves (x = 3 and x = 4
    are lower), and the maximum at x = 7, five steps on."""
    world = FakeWorld(length=12, goal=13, max_steps=1000)
    return world, FakeFeatureLearner((sense(world, 2.0) + sense(world, 7.0))[None, :])


def start(world: FakeWorld, features: FakeFeatureLearner, x: float = 0.0) -> OptionContext:
    world.reset(np.random.default_rng(0))
    ctx = OptionContext(world, features, 1.0, world.place(np.array([x, 0.0, 0.0])))
    ctx.begin_option()
    return ctx


def test_the_profile_of_the_known_answers_is_as_stated() -> None:
    world, features = two_bumps()
    a = [features.activation(sense(world, x), 0) for x in range(9)]
    assert a[2] > max(a[1], a[3], a[4]) and a[7] > max(a[2], a[6], a[8])
    assert a[6] < a[2] < a[7]


def test_without_a_compound_move_that_climbs_it_stops_where_the_primitives_do() -> None:
    world, features = two_bumps()
    ctx = start(world, features)
    law().run(ctx, AHEAD)  # every pair: ahead-ahead reaches x = 4, lower than x = 2
    assert world.pose[0] == 2.0 and ctx.steps == 2


def test_a_compound_move_carries_the_climb_over_the_dip_by_lookahead() -> None:
    world, features = two_bumps()
    ctx = start(world, features)
    law(moves=["ahead*5"]).run(ctx, AHEAD)
    # x = 0 -> 1 -> 2 on primitives (4 peeks each), then ahead*5 (4 + 5 peeks) to x = 7, where
    # neither the primitives (4) nor ahead*5 to x = 12 (5) climb
    assert world.pose[0] == 7.0
    assert ctx.steps == 7
    assert ctx.peeks == 4 + 4 + 9 + 9


def test_sampled_climbs_to_the_same_pose_with_real_steps_and_no_peek() -> None:
    world, features = two_bumps()
    ctx = start(world, features)
    law(moves=["ahead*5"], mode="sampled").run(ctx, AHEAD)
    assert world.pose[0] == 7.0
    assert ctx.peeks == 0
    # sampling the primitives costs 7 steps at x = 0 (back collides and is not undone), 8
    # elsewhere; ahead*5 costs 10 to sample; the moves taken are 1 + 1 + 5 steps
    assert ctx.steps == (7 + 1) + (8 + 1) + (8 + 10 + 5) + (8 + 10)
    assert ctx.collisions == 1


def test_sampling_stops_when_the_episode_ends_on_the_way() -> None:
    world = FakeWorld(length=12, goal=12, max_steps=1000)
    features = FakeFeatureLearner((sense(world, 2.0) + sense(world, 7.0))[None, :])
    ctx = start(world, features)
    law(moves=["ahead*5"], mode="sampled").run(ctx, AHEAD)  # sampling ahead*5 from 7 reaches 12
    assert ctx.terminated and world.pose[0] == 12.0


def test_forbid_inverse_drops_the_inverse_from_the_primitives_and_the_compound_moves() -> None:
    world = FakeWorld()
    primitives, compounds = law(forbid_inverse=True).moves_for(world, AHEAD)
    assert primitives == ((AHEAD,), (LEFT,), (RIGHT,))
    assert all(BACK not in m for m in compounds)
    _, every_pair = law().moves_for(world, AHEAD)
    assert len(every_pair) == 12  # 16 pairs less the four (action, inverse)
    assert (AHEAD, BACK) not in every_pair and (LEFT, AHEAD) in every_pair


def test_forbid_inverse_never_takes_the_inverse_by_lookahead() -> None:
    world, features = two_bumps()
    ctx = OptionContext(world, features, 1.0, world.reset(np.random.default_rng(0)))
    ctx = start(world, features, 5.0)  # the best primitive from x = 5 is back, to x = 4? no:
    # x = 6 is higher than 4, so ahead; start at x = 4 instead, where back (to x = 3) climbs
    ctx = start(world, features, 4.0)
    law(forbid_inverse=True).run(ctx, AHEAD)
    assert world.pose[0] == 7.0  # went on ahead to the maximum at 7 rather than back to 2
    ctx = start(world, features, 4.0)
    law().run(ctx, AHEAD)
    assert world.pose[0] == 2.0


def test_moves_parse_with_repeats_and_bad_moves_say_why() -> None:
    assert parse_move("left*10-ahead*4-right*10", NAMES) == (2,) * 10 + (0,) * 4 + (3,) * 10
    assert parse_move("ahead", NAMES) == (0,)
    with pytest.raises(sopta.SoptaError, match="unknown primitive 'sideways'"):
        parse_move("left-sideways", NAMES)
    with pytest.raises(sopta.SoptaError, match="needs a count"):
        parse_move("ahead*0", NAMES)
    with pytest.raises(sopta.SoptaError, match="unknown primitive"):
        law(moves=["up"]).moves_for(FakeWorld(), AHEAD)


def test_the_distances_are_the_norms() -> None:
    rows = np.array([[3.0, 4.0], [0.0, 0.0]])
    assert compound_distances(rows, np.zeros(2)).tolist() == [5.0, 0.0]


def test_the_law_conforms_to_the_kit() -> None:
    # The kit's watched world passes World.inverse_action on, so the default pairs (which need
    # undoing) are looked along with ctx.peek_path, and the sampled mode undoes its samples
    for config in (None, {"mode": "sampled"}):
        results = check_control_law("compound_hill_climbing", config)
        assert {r.status for r in results} <= {"passed", "skipped"}


@pytest.mark.parametrize("mode", ["lookahead", "sampled"])
def test_compound_climbs_are_deterministic_and_end_with_the_episode(mode: str) -> None:
    ends = []
    for _ in range(2):
        world, features = two_bumps()
        ctx = start(world, features)
        law(moves=["ahead*5", "left-ahead"], mode=mode).run(ctx, AHEAD)
        ends.append((world.pose.tolist(), ctx.steps, ctx.peeks))
    assert ends[0] == ends[1]
    for cap in (1, 3, 9, 20):
        world = FakeWorld(length=12, goal=13, max_steps=cap)
        features = FakeFeatureLearner((sense(world, 2.0) + sense(world, 7.0))[None, :])
        ctx = start(world, features)
        law(moves=["ahead*5"], mode=mode).run(ctx, AHEAD)  # never steps after the cap
        assert ctx.steps <= cap


def test_a_learner_that_redefines_its_activation_is_honoured() -> None:
    class Counting(FakeFeatureLearner):
        calls = 0

        def activation(self, x: FloatArray, unit: int) -> float:
            Counting.calls += 1
            return 2.0 * super().activation(x, unit)  # the same order of poses

    world, features = two_bumps()
    counting = Counting(features.prototypes)
    ctx = start(world, counting)
    law(moves=["ahead*5"]).run(ctx, AHEAD)
    assert world.pose[0] == 7.0 and Counting.calls > 0
