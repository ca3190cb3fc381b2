"""Exploration that finds far goals (issue 24): the learner's own option model
(``sopta.OptionModel``), the MBIE-EB bonus over SARSA(lambda) (``count_bonus``), prioritized
sweeping (``option_sweep``) and the frontier-return explorer (``frontier``): known answers on
hand-made chains, and each learner in a real small experiment on the T-maze."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

import sopta
from sopta import OptionModel, State
from sopta._config.models import load_experiment
from sopta._experiment.driver import run_experiment
from sopta.testing import FakeFeatureLearner, FakeWorld
from sopta_plugins.count_bonus import CountBonusConfig, build_count_bonus
from sopta_plugins.frontier import Frontier
from sopta_plugins.option_sweep import OptionSweep
from sopta_plugins.sarsa_lambda import SarsaLambda

ROOT = Path(__file__).resolve().parents[1]


def _state(s: int) -> State:
    return State(s, np.zeros(0), None)


def _walk_chain(learner: sopta.Learner, n: int, reward: float, duration: int) -> None:
    """One episode along the chain 0 -> 1 -> ... -> n-1 -> goal: every option is worth 0 but
    the last, which ends the episode at the goal with ``reward``."""
    learner.begin_episode(_state(0))
    for s in range(1, n):
        learner.step(0.0, duration, _state(s))
    learner.end_episode(reward, duration, _state(n - 1), terminated=True)


# -- the option model ------------------------------------------------------------------------
def test_the_model_backs_up_the_mean_return_and_the_discount_to_each_next_state() -> None:
    model = OptionModel(3, 1, gamma=0.5)
    # (0, 0) ended in 1 after 1 step (reward 2) and in 2 after 2 steps (reward 4)
    model.record(0, 0, 2.0, 1, 1)
    model.record(0, 0, 4.0, 2, 2)
    q = np.array([[0.0], [10.0], [20.0]])
    target = model.targets(q)
    # mean return 3, then 1/2 * 0.5 * V(1) + 1/2 * 0.25 * V(2) = 2.5 + 2.5
    assert target[0, 0] == pytest.approx(3.0 + 2.5 + 2.5)
    # untried pairs keep their values (R-max's optimism lives there)
    assert target[1, 0] == 10.0 and target[2, 0] == 20.0
    # an execution that ended the episode counts, with its reward and no bootstrap
    model.record(0, 0, 9.0, 3, None)
    assert model.targets(q)[0, 0] == pytest.approx((2 + 4 + 9) / 3 + (0.5 * 10 + 0.25 * 20) / 3)


def test_value_iteration_solves_a_chain_exactly() -> None:
    model = OptionModel(4, 1, gamma=0.9)
    for s in range(3):
        model.record(s, 0, 0.0, 2, s + 1)
    model.record(3, 0, 100.0, 1, None)
    q = np.zeros((4, 1))
    assert model.value_iteration(q) < 10
    np.testing.assert_allclose(q[:, 0], [100 * 0.81**3, 100 * 0.81**2, 100 * 0.81, 100])


def test_reach_values_are_the_discounted_probability_of_getting_there() -> None:
    model = OptionModel(4, 2, gamma=0.9)
    model.record(0, 0, 0.0, 1, 1)  # option 0: 0 -> 1 -> 2, one step each
    model.record(1, 0, 0.0, 1, 2)
    model.record(0, 1, 0.0, 1, 3)  # option 1 from 0: half the time to 2 in 1 step, else 3
    model.record(0, 1, 0.0, 1, 2)
    goal = np.array([False, False, True, False])
    h = model.reach_values(goal)
    assert h[0, 0] == pytest.approx(0.81)
    assert h[0, 1] == pytest.approx(0.45)
    assert h[1, 0] == pytest.approx(0.9)
    assert h[3].max() == 0.0  # no known way on from 3


def test_the_models_sweep_backs_a_found_reward_up_a_five_state_chain_in_one_episode() -> None:
    sweep = OptionSweep(5, 1, gamma=0.9, epsilon=0.0, episode_sweeps=0, budget=10)
    _walk_chain(sweep, 5, reward=100.0, duration=2)
    # prioritized sweeping alone (no full sweeps): the reward reached the first state at once
    np.testing.assert_allclose(sweep.q[:, 0], 100 * 0.81 ** np.arange(4, -1, -1.0))
    # one-step SARSA (lambda = 0, alpha = 1) learns only the last pair in that episode
    sarsa = SarsaLambda(5, 1, gamma=0.9, lam=0.0, alpha=1.0, epsilon=0.0)
    _walk_chain(sarsa, 5, reward=100.0, duration=2)
    np.testing.assert_allclose(sarsa.q[:, 0], [0, 0, 0, 0, 100])


def test_a_sweep_stops_at_its_budget() -> None:
    sweep = OptionSweep(5, 1, gamma=0.9, epsilon=0.0, episode_sweeps=0, budget=2)
    _walk_chain(sweep, 5, reward=100.0, duration=2)
    # the goal pair and the one before it: two backups after the last option
    np.testing.assert_allclose(sweep.q[:, 0], [0, 0, 0, 81, 100])


def test_r_max_optimism_values_untried_pairs_and_the_bonus_fades_with_tries() -> None:
    learner = OptionSweep(2, 2, gamma=1.0, epsilon=0.0, beta=8.0, untried_value=50.0)
    learner.begin_episode(_state(0))
    learner.end_episode(1.0, 1, _state(0), terminated=True)
    tried = int(np.argmax(learner.model.tries[0]))
    # the explored pair: its return plus beta / sqrt(1); the other still at R-max's value
    assert learner.q_explore[0, tried] == pytest.approx(1.0 + 8.0)
    assert learner.q_explore[0, 1 - tried] == 50.0
    assert learner.q[0, tried] == pytest.approx(1.0)  # the task's values carry no bonus
    for _ in range(3):  # the untried pair is chosen next (50 > 9)
        learner.begin_episode(_state(0))
        learner.end_episode(1.0, 1, _state(0), terminated=True)
    assert learner.model.tries[0].tolist() == [2, 2]
    assert learner.q_explore[0].tolist() == pytest.approx([1 + 8 / math.sqrt(2)] * 2)


# -- the count bonus over SARSA(lambda) ------------------------------------------------------
def _count_bonus(beta: float, n_states: int, n_actions: int, **inner: object):
    config = CountBonusConfig(beta=beta, inner={"type": "sarsa_lambda", **inner})
    context = sopta.BuildContext(seed=3, n_states=n_states, n_actions=n_actions, n_features=0)
    return build_count_bonus(config, context)


def test_the_count_bonus_on_a_hand_made_chain() -> None:
    # one-step SARSA with alpha = 1 and gamma = 1: Q(s, o) becomes the shaped target
    learner = _count_bonus(6.0, 2, 1, alpha=1.0, lam=0.0, gamma=1.0, epsilon=0.0)
    for episode in range(2):
        learner.begin_episode(_state(0))
        learner.step(0.0, 1, _state(1))
        learner.end_episode(0.0, 1, _state(1), terminated=True)
        if episode == 0:  # first tries: beta / sqrt(1) each; Q(1, .) was 0 when 0 backed up
            np.testing.assert_allclose(learner.inner.q[:, 0], [6.0, 6.0])
    # second tries: beta / sqrt(2), and state 0 bootstraps on Q(1, 0) = 6
    np.testing.assert_allclose(learner.inner.q[:, 0], [6 / math.sqrt(2) + 6, 6 / math.sqrt(2)])
    assert learner.counts.tolist() == [[2], [2]]


def test_the_count_bonus_with_beta_zero_is_sarsa_lambda_itself() -> None:
    def run(learner: sopta.Learner) -> list[float]:
        world = FakeWorld(length=8)
        features = FakeFeatureLearner.for_world(world)
        options: list[sopta.Option] = [
            sopta.PrimitiveOption(a, name) for a, name in enumerate(world.action_names)
        ]
        agent = sopta.Agent(world, features, learner, options)
        rng = np.random.default_rng(0)
        return [sopta.run_episode(agent, rng, episode=e).ret for e in range(15)]

    world = FakeWorld(length=8)
    n_states = FakeFeatureLearner.for_world(world).max_units
    settings = {"alpha": 0.3, "gamma": 0.99, "epsilon": 0.2}
    wrapped = _count_bonus(0.0, n_states, world.n_actions, **settings)
    plain = SarsaLambda(n_states, world.n_actions, seed=3, **settings)  # type: ignore[arg-type]
    assert run(wrapped) == run(plain)
    np.testing.assert_array_equal(wrapped.inner.q, plain.q)
    assert wrapped.counts.sum() > 0


def test_the_count_bonus_refuses_an_unknown_or_recursive_inner_learner() -> None:
    context = sopta.BuildContext(seed=0, n_states=3, n_actions=2, n_features=0)
    with pytest.raises(sopta.ConfigFieldError, match=r"inner\.type"):
        build_count_bonus(CountBonusConfig(inner={"type": "nonesuch"}), context)
    with pytest.raises(sopta.ConfigFieldError, match="wrap itself"):
        build_count_bonus(CountBonusConfig(inner={"type": "count_bonus"}), context)
    with pytest.raises(sopta.ConfigFieldError, match="inner"):
        build_count_bonus(CountBonusConfig(inner={"type": "sarsa_lambda", "alpha": 7}), context)


# -- the frontier explorer -------------------------------------------------------------------
def test_the_frontier_is_the_least_tried_reached_state() -> None:
    learner = Frontier(5, 2, seed=0)
    assert learner.choose_target() == -1  # nothing reached yet
    for _ in range(3):
        learner.model.record(0, 0, 0.0, 1, 1)
    learner.model.record(1, 1, 0.0, 1, 2)
    learner.model.record(1, 0, 0.0, 1, 0)
    # visits: 0 left 3 times, 1 twice, 2 reached but never left, 3 and 4 never reached
    assert learner.choose_target() == 2
    learner.model.record(2, 0, 0.0, 1, 0)
    learner.model.record(2, 1, 0.0, 1, 0)
    learner.model.record(2, 1, 0.0, 1, 0)
    assert learner.choose_target() == 1  # now 1 (2 visits) is tried least of 0, 1, 2


def test_the_frontier_explorer_goes_to_its_target_then_tries_what_it_tried_least() -> None:
    learner = Frontier(4, 2, seed=0, gamma=0.9, explore=1.0, explore_decay=1.0)
    # a chain 0 -o1-> 1 -o1-> 2; option 0 goes back to 0; 2 was reached, never left
    for s in (0, 1):
        learner.model.record(s, 1, 0.0, 1, s + 1)
        learner.model.record(s, 0, 0.0, 1, 0)
        learner.model.record(s, 0, 0.0, 1, 0)
    learner.model.record(0, 0, 0.0, 1, 0)
    assert learner.begin_episode(_state(0)) == 1 and learner.target == 2
    assert learner.step(0.0, 1, _state(1)) == 1  # on towards the target
    learner.model.record(2, 1, 0.0, 1, 0)  # 2 has tried option 1 once, option 0 never
    assert learner.step(0.0, 1, _state(2)) == 0  # there: the option it tried least
    assert learner.targets_reached == 1
    learner.end_episode(0.0, 1, _state(0), terminated=True)


# -- each learner in a real experiment on the T-maze -----------------------------------------
LEARNERS = {
    "count_bonus": "{type: count_bonus, beta: 20.0, inner: {type: sarsa_lambda, gamma: 0.999}}",
    "option_sweep": "{type: option_sweep, gamma: 0.999, beta: 20.0, untried_value: 100.0}",
    "frontier": "{type: frontier, gamma: 0.999, explore_decay: 0.8}",
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(LEARNERS))
def test_each_explorer_learns_the_tmaze_in_a_small_experiment(name: str, tmp_path: Path) -> None:
    experiment = load_experiment(
        ROOT / "configs" / "sopta.yaml",
        [
            "runs=1",
            "episodes=12",
            "agent.explorer.steps=4000",
            f"agent.learner={LEARNERS[name]}",
            "conditions={options: {}}",
        ],
    )
    run_experiment(experiment, tmp_path / "out", quiet=True)
    run = tmp_path / "out/conditions/options/run-0"
    with (run / "episodes.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 12
    decisions = sum(int(row["decisions"]) for row in rows)
    arrays, _meta = sopta.load_state(run / "policy.npz", kind="learner", name=name)
    # the learner counted every option the runtime executed, from the same (R, k, s') stream
    tries = arrays["counts"] if name == "count_bonus" else arrays["model_tries"]
    assert int(tries.sum()) == decisions
    if name != "count_bonus":
        # the model's end-of-episode executions are the episodes themselves
        next_counts = arrays["model_next_count"]
        assert int(tries.sum() - next_counts.sum()) == len(rows)


def test_the_compiled_sweep_agrees_with_the_numpy_reference() -> None:
    rng = np.random.default_rng(5)
    for trial in range(20):
        n_states, n_options = int(rng.integers(2, 9)), int(rng.integers(1, 4))
        models = [
            OptionModel(n_states, n_options, gamma=0.95, accelerate=fast) for fast in (True, False)
        ]
        for _ in range(int(rng.integers(5, 60))):
            s, o = int(rng.integers(n_states)), int(rng.integers(n_options))
            ends = rng.random() < 0.15
            row = (s, o, float(rng.normal(0, 10)), int(rng.integers(1, 5)))
            nxt = None if ends else int(rng.integers(n_states))
            for model in models:
                model.record(*row, nxt)
        start = rng.normal(0, 5, (n_states, n_options))
        bonus = rng.random((n_states, n_options)) if trial % 2 else None
        s, o = int(rng.integers(n_states)), int(rng.integers(n_options))
        tables = [start.copy(), start.copy()]
        done = [
            model.sweep(table, s, o, bonus=bonus, budget=30, threshold=1e-6)
            for model, table in zip(models, tables, strict=True)
        ]
        assert done[0] == done[1]
        np.testing.assert_allclose(tables[0], tables[1], rtol=1e-12, atol=1e-12)
