"""The agent loop and OptionContext, on the fakes of sopta.testing."""

from __future__ import annotations

import numpy as np
import pytest

import sopta
from sopta._experiment.assembly import seeds_for
from sopta._runtime.agent import Agent, run_episode
from sopta.testing import FakeControlLaw, FakeFeatureLearner, FakeLearner, FakeWorld


def make_agent(options: list[sopta.Option], *, gamma: float = 1.0, goal: int = 10) -> Agent:
    world = FakeWorld(length=10, goal=goal, max_steps=50)
    features = FakeFeatureLearner.for_world(world, 5)
    return Agent(world, features, FakeLearner(0, gamma), options, n_features=5)


def test_primitive_options_take_one_step_per_decision() -> None:
    agent = make_agent([sopta.PrimitiveOption(a, n) for a, n in enumerate(FakeWorld.action_names)])
    record = run_episode(agent, np.random.default_rng(0))
    assert record.reached_goal and record.steps == 10 and record.decisions == 10
    calls = agent.learner.calls  # type: ignore[attr-defined]
    assert calls[0][0] == "begin" and calls[-1][0] == "end"
    assert all(duration == 1 for kind, _, duration, _ in calls[1:])
    assert record.ret == pytest.approx(100.0)  # terminal reward 10 * x at the goal


def test_the_goal_interrupts_an_option_and_rewards_are_discounted() -> None:
    law = FakeControlLaw(steps=4)
    agent = make_agent([sopta.ControlLawOption(0, "four-ahead", [law])], gamma=0.5)
    record = run_episode(agent, np.random.default_rng(0))
    # 4 + 4 + 2 steps: the third option is cut by the goal after 2 steps
    assert record.decisions == 3 and record.steps == 10 and record.reached_goal
    kind, reward, duration, _ = agent.learner.calls[-1]  # type: ignore[attr-defined]
    assert (kind, duration) == ("end", 2)
    # the terminal reward (100) came on the option's second step: discounted once by gamma
    assert reward == pytest.approx(0.5 * 100.0)


def test_truncation_ends_the_episode_without_the_goal() -> None:
    agent = make_agent([sopta.PrimitiveOption(1, "back")])  # backs into the wall forever
    record = run_episode(agent, np.random.default_rng(0))
    assert not record.reached_goal and record.steps == 50 and record.collisions == 50
    assert agent.learner.calls[-1][0] == "truncated"  # type: ignore[attr-defined]


def test_an_option_that_takes_no_step_is_an_error() -> None:
    class Idle(sopta.Option):
        name = "idle"

        def execute(self, ctx: sopta.OptionContext) -> None:
            return None

    with pytest.raises(sopta.SoptaError, match="ended without taking a step"):
        run_episode(make_agent([Idle()]), np.random.default_rng(0))


def test_recording_keeps_every_pose_and_each_option_start() -> None:
    agent = make_agent([sopta.ControlLawOption(0, "four-ahead", [FakeControlLaw(4)])])
    record = run_episode(agent, np.random.default_rng(0), learn=False, record=True)
    assert record.trajectory is not None and record.option_starts is not None
    assert len(record.trajectory) == record.steps + 1
    assert [p[0] for p in record.option_starts] == [0.0, 4.0, 8.0]
    assert record.option_names == ["four-ahead"] * 3


def test_stepping_after_the_end_is_refused() -> None:
    world = FakeWorld(length=2, goal=1)
    features = FakeFeatureLearner.for_world(world, 3)
    ctx = sopta.OptionContext(world, features, 1.0, world.reset(np.random.default_rng(0)))
    assert ctx.step(0) is False and ctx.terminated
    with pytest.raises(sopta.SoptaError, match="after the episode ended"):
        ctx.step(0)


def test_seeds_depend_only_on_base_seed_and_run() -> None:
    assert seeds_for(0, 3) == seeds_for(0, 3)
    assert seeds_for(0, 3) != seeds_for(0, 4) != seeds_for(1, 3)
    assert len(set(seeds_for(0, 0).values())) == 5


class _OnlyOption1:
    """An initiation rule that offers option 1 only of 4 (what Agent.initiation rules do)."""

    def reset(self) -> None:
        pass

    def available(self, state: int) -> np.ndarray:
        return np.array([False, True, False, False])

    def update(self, state: int, option: int, next_state: int) -> None:
        pass


class _Stubborn(FakeLearner):
    """Chooses its option whatever the state offers: a learner that breaks the contract."""

    def _choice(self, state: sopta.State) -> int:
        return self.action


@pytest.mark.parametrize("learn", [True, False])
def test_a_decision_outside_the_available_options_is_refused(learn: bool) -> None:
    world = FakeWorld(length=10, goal=10, max_steps=50)
    options = [sopta.PrimitiveOption(a, n) for a, n in enumerate(FakeWorld.action_names)]
    features = FakeFeatureLearner.for_world(world, 5)
    agent = Agent(world, features, _Stubborn(0), options, n_features=5)
    agent.initiation = (_OnlyOption1(),)  # type: ignore[assignment]
    call = "begin_episode" if learn else "greedy"
    with pytest.raises(sopta.SoptaError, match=rf"learner _Stubborn\.{call} chose option 0 .*"):
        run_episode(agent, np.random.default_rng(0), learn=learn)
    # a learner that honours State.available runs
    agent = Agent(world, features, FakeLearner(0), options, n_features=5)
    agent.initiation = (_OnlyOption1(),)  # type: ignore[assignment]
    assert run_episode(agent, np.random.default_rng(0), learn=learn).decisions >= 1


def test_a_decision_that_is_no_option_index_is_refused() -> None:
    options = [sopta.PrimitiveOption(a, n) for a, n in enumerate(FakeWorld.action_names)]
    agent = make_agent(options)
    agent.learner.action = 7  # type: ignore[attr-defined]
    with pytest.raises(sopta.SoptaError, match=r"chose option 7, but there are 4 options"):
        run_episode(agent, np.random.default_rng(0))
