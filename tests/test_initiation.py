"""Initiation sets learned within an episode: SelfLoopBlocker and RepeatLimit, alone, combined
by the agent, and in episodes of the real agent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sopta
from sopta._config.models import load_experiment
from sopta._experiment.assembly import build_agent, learn_features, seeds_for
from sopta._runtime.options import RepeatLimit, SelfLoopBlocker

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper.yaml"


def test_an_option_that_looped_is_not_offered_until_the_state_changes() -> None:
    blocker = SelfLoopBlocker(4)
    assert blocker.available(3) is None
    blocker.update(3, 1, 3)  # option 1 from state 3 ended in state 3
    assert blocker.available(3).tolist() == [True, False, True, True]  # type: ignore[union-attr]
    assert blocker.available(2) is None  # other states offer everything
    blocker.update(3, 2, 3)
    assert blocker.available(3).tolist() == [True, False, False, True]  # type: ignore[union-attr]
    blocker.update(3, 0, 5)  # reached another state: the block is lifted
    assert blocker.available(3) is None
    blocker.update(5, 0, 5)
    blocker.reset()
    assert blocker.available(5) is None


def test_when_every_option_looped_all_are_offered_again() -> None:
    blocker = SelfLoopBlocker(2)
    blocker.update(0, 0, 0)
    blocker.update(0, 1, 0)
    assert blocker.available(0) is None


def test_an_option_is_offered_at_most_limit_times_per_state_and_episode() -> None:
    limit = RepeatLimit(n_states=3, n_options=2, limit=2)
    for _ in range(2):
        assert limit.available(1) is None
        limit.update(1, 0, 2)
    assert limit.available(1).tolist() == [False, True]  # type: ignore[union-attr]
    assert limit.available(2) is None
    limit.update(1, 1, 2)
    limit.update(1, 1, 2)
    assert limit.available(1) is None  # every option at the cap: all are offered again
    limit.reset()
    limit.update(1, 1, 0)
    assert limit.available(1) is None
    with pytest.raises(sopta.SoptaError, match="at least 1"):
        RepeatLimit(3, 2, 0)


@pytest.fixture(scope="module")
def features():  # type: ignore[no-untyped-def]
    experiment = load_experiment(PAPER, ["agent.explorer.steps=3000"])
    with pytest.warns(UserWarning, match="covered"):
        learned, _ = learn_features(
            experiment.conditions["options"], experiment.registry, experiment.config_dir, 5
        )
    return learned


def _agent(features, overrides: list[str]):  # type: ignore[no-untyped-def]
    experiment = load_experiment(PAPER, ["agent.explorer.steps=3000", *overrides])
    return build_agent(
        experiment.conditions["options"],
        experiment.registry,
        features,
        config_dir=experiment.config_dir,
        seeds=seeds_for(0, 0),
    )


def test_episodes_of_the_real_agent_respect_the_rules(features) -> None:  # type: ignore[no-untyped-def]
    """Replaying the rules on a recorded greedy episode: every decision was offered when it was
    taken, and the rules did block something (the test would notice a rule that never acts)."""
    agent = _agent(
        features,
        [
            "agent.actions.block_self_loops=true",
            "agent.actions.max_repeats=2",
            "agent.world.max_steps=600",
        ],
    )
    assert [type(rule) for rule in agent.initiation] == [SelfLoopBlocker, RepeatLimit]
    rng = np.random.default_rng(0)
    for episode in range(4):
        sopta.run_episode(agent, rng, episode=episode)
    record = sopta.run_episode(agent, rng, learn=False, record=True)
    winners, names = record.winners, record.option_names
    assert winners is not None and names is not None
    index = {option.name: i for i, option in enumerate(agent.options)}
    replay = _agent(
        features, ["agent.actions.block_self_loops=true", "agent.actions.max_repeats=2"]
    )
    blocked_somewhere = False
    for i, name in enumerate(names):
        offered = replay.offered(winners[i])
        blocked_somewhere |= offered is not None
        assert offered is None or offered[index[name]], f"decision {i} ({name}) was not offered"
        for rule in replay.initiation:
            rule.update(winners[i], index[name], winners[i + 1])
    assert blocked_somewhere


def test_without_rules_the_agent_offers_every_option(features) -> None:  # type: ignore[no-untyped-def]
    agent = _agent(features, [])
    assert agent.initiation == ()
    assert agent.offered(0) is None
