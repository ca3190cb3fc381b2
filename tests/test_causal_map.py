"""The causal map (the SSH causal level): the core's records, the transition_counts plugin, and
the agent recording every option it executes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import sopta
from sopta import OptionTransitions
from sopta.testing import check_causal_map
from sopta_plugins.causal_map import TransitionCounts


def _batch(rows: list[tuple[int, int, int, int, float, float, float, float, bool, bool]]):
    columns = list(zip(*rows, strict=True))
    return OptionTransitions(
        state=np.array(columns[0]),
        option=np.array(columns[1]),
        next_state=np.array(columns[2]),
        steps=np.array(columns[3]),
        reward=np.array(columns[4], dtype=float),
        pose=np.stack([np.array(columns[i], dtype=float) for i in (5, 6, 7)], axis=1),
        terminated=np.array(columns[8]),
        truncated=np.array(columns[9]),
    )


def _small_map() -> TransitionCounts:
    causal_map = TransitionCounts(n_states=3, n_options=2)
    causal_map.record(
        _batch(
            [
                # state 0, option 1 -> 2 twice (10 and 20 steps), -> 1 once
                (0, 1, 2, 10, -5.0, 1.0, 1.0, 0.0, False, False),
                (0, 1, 2, 20, 0.0, 3.0, 1.0, np.pi / 2, False, False),
                (0, 1, 1, 5, 0.0, 0.0, 4.0, 0.0, False, False),
                # a self-loop, a goal, and an execution cut by the step cap
                (1, 0, 1, 7, 0.0, 0.0, 4.0, 0.0, False, False),
                (2, 0, 2, 3, 800.0, 9.0, 9.0, 0.0, True, False),
                (2, 1, 0, 4, 300.0, 5.0, 5.0, 0.0, False, True),
            ]
        )
    )
    return causal_map


def test_outcomes_are_counts_durations_rewards_and_positions() -> None:
    outcome = _small_map().outcomes(0, 1)
    assert outcome.next_state.tolist() == [2, 1]  # most frequent first
    assert outcome.count.tolist() == [2, 1]
    assert outcome.mean_steps.tolist() == [15.0, 5.0]
    assert outcome.mean_reward.tolist() == [-2.5, 0.0]
    assert outcome.mean_position.tolist() == [[2.0, 1.0], [0.0, 4.0]]
    assert outcome.total == 3


def test_goals_and_cut_executions_are_not_transitions() -> None:
    causal_map = _small_map()
    goal = causal_map.outcomes(2, 0)
    assert goal.terminated == 1 and goal.count.sum() == 0 and goal.total == 1
    assert causal_map.outcomes(2, 1).total == 0  # cut by the step cap: it did not finish
    assert causal_map.executions == 6
    assert causal_map.outcomes(1, 1).total == 0  # never tried


def test_state_poses_are_the_spread_of_where_options_ended() -> None:
    causal_map = _small_map()
    poses = causal_map.state_poses(2)
    assert poses is not None and poses.count == 2
    assert poses.mean_position.tolist() == [2.0, 1.0]
    assert poses.position_std == pytest.approx(1.0)  # x = 1, 3; y = 1, 1
    assert poses.heading_std == pytest.approx(np.sqrt(-2 * np.log(np.sqrt(0.5))))
    assert causal_map.state_poses(0) is None  # no option ended in state 0
    assert causal_map.states() == [1, 2]


def test_save_load_round_trip_is_exact(tmp_path: Path) -> None:
    causal_map = _small_map()
    causal_map.save(tmp_path / "map.npz")
    loaded = TransitionCounts.load(tmp_path / "map.npz")
    for name in TransitionCounts._ARRAYS:
        assert np.array_equal(getattr(loaded, name), getattr(causal_map, name)), name
    assert loaded.outcomes(0, 1).count.tolist() == [2, 1]


def test_a_foreign_or_doctored_file_is_refused_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "map.npz"
    sopta.save_state(path, kind="learner", name="sarsa_lambda", arrays={})
    with pytest.raises(sopta.SoptaError, match=r"map\.npz"):
        TransitionCounts.load(path)
    sopta.save_state(
        path,
        kind="causal_map",
        name="transition_counts",
        arrays={"count": np.zeros(3)},
        meta={"n_states": 10**6, "n_options": 4},
    )
    with pytest.raises(sopta.SoptaError, match="out of range"):
        TransitionCounts.load(path)
    good = _small_map()
    good.count[0, 1, 2] = -1
    good.save(path)
    with pytest.raises(sopta.SoptaError, match="'count' holds negative"):
        TransitionCounts.load(path)


def test_out_of_range_states_are_refused() -> None:
    causal_map = TransitionCounts(n_states=2, n_options=2)
    with pytest.raises(sopta.SoptaError, match="next state is outside"):
        causal_map.record(_batch([(0, 0, 5, 1, 0.0, 0.0, 0.0, 0.0, False, False)]))
    with pytest.raises(sopta.SoptaError, match="option 3 is outside"):
        causal_map.outcomes(0, 3)


def test_transitions_check_their_shapes() -> None:
    with pytest.raises(sopta.SoptaError, match="pose must have shape"):
        OptionTransitions(
            state=np.zeros(2, dtype=int),
            option=np.zeros(2, dtype=int),
            next_state=np.zeros(2, dtype=int),
            steps=np.ones(2, dtype=int),
            reward=np.zeros(2),
            pose=np.zeros((2, 2)),
            terminated=np.zeros(2, dtype=bool),
            truncated=np.zeros(2, dtype=bool),
        )


def test_the_plugin_passes_the_conformance_kit() -> None:
    check_causal_map("transition_counts")


@pytest.mark.filterwarnings("ignore:random_walk. exploration covered")
def test_the_agent_records_every_option_it_executes_in_the_real_world() -> None:
    """Every decision of every training episode reaches the map: executions that ended in a
    state, at the goal, or cut by the step cap add up to the episodes' decisions."""
    from sopta._config.models import load_experiment
    from sopta._experiment.assembly import build_agent, learn_features, seeds_for

    paper = Path(__file__).resolve().parents[1] / "configs" / "paper.yaml"
    experiment = load_experiment(paper, ["agent.explorer.steps=3000", "agent.world.max_steps=300"])
    config = experiment.conditions["options"]
    seeds = seeds_for(0, 0)
    features, _ = learn_features(config, experiment.registry, experiment.config_dir, 1)
    agent = build_agent(
        config, experiment.registry, features, config_dir=experiment.config_dir, seeds=seeds
    )
    assert isinstance(agent.causal_map, TransitionCounts)
    rng = np.random.default_rng(3)
    records = [sopta.run_episode(agent, rng, episode=i) for i in range(3)]
    assert agent.causal_map.executions == sum(r.decisions for r in records)
    assert int(agent.causal_map.cut.sum()) == sum(not r.reached_goal for r in records)
    # greedy episodes are evaluation, not experience: they are not recorded
    sopta.run_episode(agent, rng, learn=False)
    assert agent.causal_map.executions == sum(r.decisions for r in records)


@pytest.mark.filterwarnings("ignore:random_walk. exploration covered")
def test_the_batch_of_an_episode_is_its_executions_row_by_row() -> None:
    """The loop records four running numbers and the pose per decision and derives the rest:
    each row's start is the last row's end, its steps and reward are its own, and only the
    episode's last execution can end at the goal or at the cap (primitive and options)."""
    from sopta._config.models import load_experiment
    from sopta._experiment.assembly import build_agent, learn_features, seeds_for

    paper = Path(__file__).resolve().parents[1] / "configs" / "paper.yaml"
    experiment = load_experiment(paper, ["agent.explorer.steps=3000", "agent.world.max_steps=300"])
    for condition in ("primitive", "options"):
        config = experiment.conditions[condition]
        features, _ = learn_features(config, experiment.registry, experiment.config_dir, 1)
        agent = build_agent(
            config,
            experiment.registry,
            features,
            config_dir=experiment.config_dir,
            seeds=seeds_for(0, 0),
        )
        batches: list[sopta.OptionTransitions] = []
        agent.causal_map.record = batches.append  # type: ignore[union-attr, method-assign]
        rng = np.random.default_rng(4)
        for episode in range(3):
            record = sopta.run_episode(agent, rng, episode=episode, record=True)
            batch = batches[-1]
            assert record.winners is not None and record.trajectory is not None
            assert batch.state.tolist() == record.winners[:-1]
            assert batch.next_state.tolist() == record.winners[1:]
            names = [o.name for o in agent.options]
            assert batch.option.tolist() == [names.index(n) for n in record.option_names or []]
            assert int(batch.steps.sum()) == record.steps and batch.steps.min() >= 1
            assert batch.reward.sum() == pytest.approx(record.ret)
            assert np.array_equal(batch.pose[-1], record.trajectory[-1])
            ends = np.cumsum(batch.steps)  # where each execution ended on the trajectory
            assert np.array_equal(batch.pose, np.array(record.trajectory)[ends])
            assert batch.terminated.tolist() == [False] * (len(batch) - 1) + [record.reached_goal]
            assert batch.truncated[:-1].sum() == 0
            assert bool(batch.truncated[-1]) == (not record.reached_goal)


def test_load_causal_map_reads_the_file_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The results store's loader finds the plugin from the file's header and lets the
    plugin's loader read the arrays: one read of the arrays, not two."""
    from sopta._config.registry import get_registry
    from sopta._experiment.jobs import load_causal_map

    saved = TransitionCounts(n_states=3, n_options=2)
    path = tmp_path / "causal_map.npz"
    saved.save(path)
    reads: list[object] = []
    real = np.load

    def counting(*args: object, **kwargs: object) -> object:
        reads.append(args[0])
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(np, "load", counting)
    loaded = load_causal_map(get_registry(), path)
    assert isinstance(loaded, TransitionCounts) and len(reads) == 1
    with pytest.raises(sopta.SoptaError, match="holds a"):
        from sopta._base.state_io import save_state

        save_state(tmp_path / "other.npz", kind="learner", name="x", arrays={})
        load_causal_map(get_registry(), tmp_path / "other.npz")
