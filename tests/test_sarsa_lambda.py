"""SMDP SARSA(lambda): hand-computed updates, backends, traces, exploration, persistence."""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

import sopta
import sopta_plugins.sarsa_lambda as sarsa_plugin
from sopta import BuildContext, State
from sopta.testing import FakeLearner
from sopta_plugins.sarsa_lambda import SarsaLambda, SarsaLambdaConfig

EMPTY = np.zeros(0)
BACKENDS = pytest.mark.parametrize("accelerate", [True, False], ids=["numba", "numpy"])


def s(winner: int) -> State:
    return State(winner, EMPTY)


def build(n_states: int = 3, n_actions: int = 1, seed: int = 0, **config: object) -> SarsaLambda:
    cfg = SarsaLambdaConfig(**config)  # type: ignore[arg-type]
    ctx = BuildContext(seed=seed, n_states=n_states, n_actions=n_actions)
    learner = sopta.get_registry().build("learner", cfg, ctx)
    assert isinstance(learner, SarsaLambda)
    return learner


# -- hand-computed updates -----------------------------------------------------------------
@BACKENDS
def test_smdp_chain_matches_hand_computed_updates(accelerate: bool) -> None:
    # chain s0 -> s1 -> s2 -> goal, one option, durations k = 1, 2, 3
    learner = build(alpha=0.5, gamma=0.9, lam=0.8, epsilon=0.0, accelerate=accelerate)
    assert learner.begin_episode(s(0)) == 0
    # delta1 = 1 + 0.9^1 Q(s1) - Q(s0) = 1 -> Q(s0) = 0.5; e(s0) = 0.9 * 0.8 = 0.72
    learner.step(1.0, 1, s(1))
    np.testing.assert_allclose(learner.q[:, 0], [0.5, 0.0, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(learner.traces[:, 0], [0.72, 0.0, 0.0], rtol=0, atol=1e-15)
    # delta2 = 2 + 0.9^2 Q(s2) - Q(s1) = 2 -> Q(s1) = 1.0, Q(s0) += 0.5*2*0.72;
    # traces decay by 0.9^2 * 0.8 = 0.648
    learner.step(2.0, 2, s(2))
    np.testing.assert_allclose(learner.q[:, 0], [1.22, 1.0, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(learner.traces[:, 0], [0.72 * 0.648, 0.648, 0.0], rtol=0, atol=1e-15)
    # goal: delta3 = 3 - Q(s2) = 3, no bootstrap
    learner.end_episode(3.0, 3, s(0), terminated=True)
    expected = [1.22 + 1.5 * 0.72 * 0.648, 1.0 + 1.5 * 0.648, 1.5]
    np.testing.assert_allclose(learner.q[:, 0], expected, rtol=0, atol=1e-14)
    assert learner.n_active_traces == 0  # cleared at the episode's end
    assert learner.episodes == 1


@BACKENDS
@pytest.mark.parametrize(
    ("traces", "expected"),
    [("replacing", 0.5 + 0.5 * 1.5 * 1.0), ("accumulating", 0.5 + 0.5 * 1.5 * 1.72)],
)
def test_revisited_state_replacing_vs_accumulating(
    accelerate: bool, traces: str, expected: float
) -> None:
    learner = build(
        n_states=1, alpha=0.5, gamma=0.9, lam=0.8, epsilon=0.0, traces=traces, accelerate=accelerate
    )
    learner.begin_episode(s(0))
    # delta = 1 + 0.9 * 0 - 0 = 1: Q = 0.5, e = 0.72
    learner.step(1.0, 1, s(0))
    # delta = 2 - 0.5 = 1.5; replacing e = 1, accumulating e = 0.72 + 1 = 1.72
    learner.end_episode(2.0, 1, s(0), terminated=True)
    assert learner.q[0, 0] == pytest.approx(expected, abs=1e-14)


@BACKENDS
def test_bootstrap_uses_the_chosen_next_option(accelerate: bool) -> None:
    learner = build(
        n_states=2, n_actions=2, alpha=0.5, gamma=0.9, epsilon=0.0, accelerate=accelerate
    )
    learner.q[...] = [[1.0, 2.0], [3.0, 0.5]]
    assert learner.begin_episode(s(0)) == 1  # greedy
    assert learner.step(0.5, 2, s(1)) == 0
    # delta = 0.5 + 0.9^2 * Q(s1, 0) - Q(s0, 1) = 0.5 + 2.43 - 2 = 0.93
    assert learner.q[0, 1] == pytest.approx(2.0 + 0.5 * 0.93, abs=1e-14)
    np.testing.assert_array_equal(learner.q[1], [3.0, 0.5])


@BACKENDS
@pytest.mark.parametrize("bootstrap", [False, True])
def test_truncation_bootstraps_only_when_configured(accelerate: bool, bootstrap: bool) -> None:
    learner = build(
        n_states=2,
        n_actions=1,
        alpha=0.5,
        gamma=0.5,
        epsilon=0.0,
        bootstrap_on_truncation=bootstrap,
        accelerate=accelerate,
    )
    learner.q[...] = [[0.0], [4.0]]
    learner.begin_episode(s(0))
    learner.end_episode(1.0, 1, s(1), terminated=False)
    delta = 1.0 + (0.5 * 4.0 if bootstrap else 0.0)
    assert learner.q[0, 0] == pytest.approx(0.5 * delta, abs=1e-15)
    learner.begin_episode(s(0))
    before = learner.q[0, 0]
    learner.end_episode(1.0, 1, s(1), terminated=True)  # a goal never bootstraps
    assert learner.q[0, 0] == pytest.approx(before + 0.5 * (1.0 - before), abs=1e-15)


# -- backends ------------------------------------------------------------------------------
def _random_run(learner: SarsaLambda, seed: int, decisions: int = 3000) -> list[int]:
    rng = np.random.default_rng(seed)
    actions = [learner.begin_episode(s(0))]
    for i in range(decisions):
        state = s(int(rng.integers(learner.n_states)))
        reward = float(rng.normal())
        duration = int(rng.integers(1, 6))
        if i % 97 == 96:
            learner.end_episode(reward, duration, state, terminated=bool(i % 2))
            actions.append(learner.begin_episode(state))
        else:
            actions.append(learner.step(reward, duration, state))
    return actions


@pytest.mark.parametrize("traces", ["replacing", "accumulating"])
@pytest.mark.parametrize("bootstrap", [False, True])
def test_numba_and_numpy_backends_are_identical(traces: str, bootstrap: bool) -> None:
    config = dict(
        alpha=0.3,
        gamma=0.95,
        lam=0.9,
        epsilon=0.2,
        epsilon_decay=0.99,
        alpha_decay=0.995,
        traces=traces,
        bootstrap_on_truncation=bootstrap,
    )
    fast = build(n_states=30, n_actions=4, seed=5, accelerate=True, **config)
    slow = build(n_states=30, n_actions=4, seed=5, accelerate=False, **config)
    assert _random_run(fast, 11) == _random_run(slow, 11)
    np.testing.assert_array_equal(fast.q, slow.q)  # bit for bit
    np.testing.assert_array_equal(fast.traces, slow.traces)
    assert fast.q.any()


# -- traces --------------------------------------------------------------------------------
def _march(learner: SarsaLambda, decisions: int) -> None:
    """Visit a new state every decision so no trace is ever refreshed."""
    learner.begin_episode(s(0))
    for i in range(1, decisions + 1):
        learner.step(0.1, 1, s(i))


@BACKENDS
def test_trace_cutoff_keeps_traces_out_of_subnormals(accelerate: bool) -> None:
    tiny = np.finfo(np.float64).tiny
    # 0.5^1100 is far below the smallest normal float (2^-1022)
    guarded = build(n_states=1201, lam=0.5, epsilon=0.0, accelerate=accelerate)
    _march(guarded, 1200)
    traces = guarded.traces
    assert not np.any((traces > 0) & (traces < tiny))
    assert np.all((traces == 0) | (traces >= guarded.trace_cutoff))
    # at most ceil(log(cutoff) / log(0.5)) decays survive, plus the newest trace
    assert guarded.n_active_traces <= math.ceil(math.log(1e-8) / math.log(0.5)) + 1

    unguarded = build(n_states=1201, lam=0.5, epsilon=0.0, trace_cutoff=0.0, accelerate=accelerate)
    _march(unguarded, 1200)
    traces = unguarded.traces
    assert np.any((traces > 0) & (traces < tiny)), "without the cutoff traces do go subnormal"


def test_lambda_zero_keeps_no_traces() -> None:
    learner = build(n_states=5, lam=0.0, epsilon=0.0)
    _march(learner, 4)
    assert learner.n_active_traces == 0
    np.testing.assert_allclose(learner.q[:4, 0], [0.01] * 4)  # one-step SARSA: alpha * 0.1


# -- exploration ---------------------------------------------------------------------------
def test_ties_are_broken_at_random_and_greedy_takes_the_lowest_index() -> None:
    learner = build(n_states=1, n_actions=4, epsilon=0.0)
    counts = np.bincount([learner.begin_episode(s(0)) for _ in range(4000)], minlength=4)
    assert counts.min() > 850  # ~1000 each: every tied action is tried
    assert learner.greedy(s(0)) == 0
    learner.q[0] = [1.0, 3.0, 3.0, 2.0]
    assert learner.greedy(s(0)) == 1
    assert {learner.begin_episode(s(0)) for _ in range(200)} == {1, 2}


def test_epsilon_explores_uniformly() -> None:
    learner = build(n_states=1, n_actions=4, epsilon=1.0)
    learner.q[0] = [10.0, 0.0, 0.0, 0.0]
    counts = np.bincount([learner.begin_episode(s(0)) for _ in range(4000)], minlength=4)
    assert counts.min() > 850


def test_schedules_decay_per_episode() -> None:
    learner = build(
        n_states=1, epsilon=0.5, epsilon_decay=0.5, epsilon_min=0.1, alpha=0.4, alpha_decay=0.9
    )
    for episode in range(5):
        learner.begin_episode(s(0))
        assert learner.epsilon == pytest.approx(max(0.1, 0.5 * 0.5**episode))
        assert learner.alpha == pytest.approx(0.4 * 0.9**episode)
        learner.end_episode(0.0, 1, s(0), terminated=True)


def test_same_seed_same_numbers_other_seed_other_choices() -> None:
    config = dict(epsilon=0.3, alpha=0.2)
    a = build(n_states=20, n_actions=4, seed=3, **config)
    b = build(n_states=20, n_actions=4, seed=3, **config)
    c = build(n_states=20, n_actions=4, seed=4, **config)
    run_a, run_b, run_c = _random_run(a, 1), _random_run(b, 1), _random_run(c, 1)
    assert run_a == run_b
    np.testing.assert_array_equal(a.q, b.q)
    assert run_a != run_c


# -- learning ------------------------------------------------------------------------------
def test_learns_to_walk_a_chain_to_its_rewarding_end() -> None:
    """A 6-state chain, options left/right, +1 at the right end: the greedy policy goes right."""
    n = 6
    learner = build(
        n_states=n,
        n_actions=2,
        seed=1,
        alpha=0.2,
        gamma=0.95,
        lam=0.8,
        epsilon=0.2,
        epsilon_decay=0.98,
    )
    for _ in range(300):
        position, action = 0, learner.begin_episode(s(0))
        for t in range(100):
            position = max(0, position - 1) if action == 0 else position + 1
            if position == n - 1:
                learner.end_episode(1.0, 1, s(0), terminated=True)
                break
            if t == 99:
                learner.end_episode(0.0, 1, s(position), terminated=False)
                break
            action = learner.step(0.0, 1, s(position))
    assert [learner.greedy(s(i)) for i in range(n - 1)] == [1] * (n - 1)
    # as epsilon decays to ~0, on-policy values approach the optimal gamma^(steps to goal - 1)
    np.testing.assert_allclose(learner.q[: n - 1, 1], 0.95 ** np.arange(n - 2, -1, -1), atol=0.05)


# -- persistence ---------------------------------------------------------------------------
@BACKENDS
def test_save_load_round_trip_continues_identically(tmp_path: Path, accelerate: bool) -> None:
    config = dict(epsilon=0.3, traces="accumulating", accelerate=accelerate)
    original = build(n_states=10, n_actions=3, seed=2, **config)
    rng = np.random.default_rng(0)
    original.begin_episode(s(0))
    for _ in range(3001):  # odd: crosses a uniform-block refill, stops mid-episode
        original.step(float(rng.normal()), 2, s(int(rng.integers(10))))
    path = tmp_path / "sarsa.npz"
    original.save(path)
    restored = build(n_states=10, n_actions=3, seed=99, **config)
    restored.load(path)
    np.testing.assert_array_equal(restored.q, original.q)
    np.testing.assert_array_equal(restored.traces, original.traces)
    for _ in range(500):
        state, reward = s(int(rng.integers(10))), float(rng.normal())
        assert restored.step(reward, 1, state) == original.step(reward, 1, state)
    np.testing.assert_array_equal(restored.q, original.q)


@BACKENDS
def test_a_pickled_learner_keeps_learning_into_its_own_table(accelerate: bool) -> None:
    """Runners may send learners to other processes: the table views must survive."""
    original = build(n_states=6, n_actions=2, seed=3, epsilon=0.2, accelerate=accelerate)
    _random_run(original, 0, decisions=200)
    copy = pickle.loads(pickle.dumps(original))
    assert _random_run(copy, 1, decisions=300) == _random_run(original, 1, decisions=300)
    np.testing.assert_array_equal(copy.q, original.q)
    assert copy.q.any()


def test_corrupted_or_foreign_files_are_refused(tmp_path: Path) -> None:
    learner = build(n_states=4, n_actions=2)
    learner.begin_episode(s(0))
    learner.step(1.0, 1, s(1))
    good = tmp_path / "good.npz"
    learner.save(good)

    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:100])
    with pytest.raises(sopta.SoptaError, match="corrupted"):
        build(n_states=4, n_actions=2).load(truncated)

    with pytest.raises(sopta.SoptaError, match="shape"):
        build(n_states=5, n_actions=2).load(good)

    foreign = tmp_path / "fake.npz"
    FakeLearner().save(foreign)
    with pytest.raises(sopta.SoptaError, match="'fake'"):
        build(n_states=4, n_actions=2).load(foreign)

    poisoned = tmp_path / "nan.npz"
    learner.q[1, 1] = np.nan
    learner.save(poisoned)
    with pytest.raises(sopta.SoptaError, match="non-finite"):
        build(n_states=4, n_actions=2).load(poisoned)

    with pytest.raises(sopta.SoptaError, match="no such file"):
        learner.load(tmp_path / "missing.npz")


# -- configuration and misuse --------------------------------------------------------------
def test_defaults_are_the_probes_parameters() -> None:
    config = SarsaLambdaConfig()
    assert (config.alpha, config.gamma, config.lam, config.epsilon, config.traces) == (
        0.1,
        1.0,
        0.9,
        0.05,
        "replacing",
    )
    assert SarsaLambda.needs_features is False


@pytest.mark.parametrize(
    "bad",
    [
        {"alpha": 0.0},
        {"gamma": 1.5},
        {"lam": -0.1},
        {"epsilon": 2.0},
        {"epsilon": 0.1, "epsilon_min": 0.2},
        {"traces": "dutch"},
        {"trace_cutoff": 1.0},
        {"alhpa": 0.1},
    ],
)
def test_bad_config_is_refused(bad: dict[str, object]) -> None:
    with pytest.raises(ValidationError):
        SarsaLambdaConfig(**bad)  # type: ignore[arg-type]


def test_misuse_is_reported() -> None:
    with pytest.raises(sopta.ConfigError, match="n_states"):
        sopta.get_registry().build("learner", SarsaLambdaConfig(), BuildContext(n_actions=4))
    learner = build(n_states=3, n_actions=2)
    with pytest.raises(sopta.SoptaError, match="before begin_episode"):
        learner.step(0.0, 1, s(0))
    with pytest.raises(sopta.SoptaError, match="outside the Q table of 3 states"):
        learner.begin_episode(s(3))
    learner.begin_episode(s(0))
    with pytest.raises(sopta.SoptaError, match="at least one step"):
        learner.step(0.0, 0, s(1))


def test_the_benchmark_runs_and_returns_sane_records() -> None:
    [bench] = sarsa_plugin.sopta_benchmarks()  # the plugin's own hook
    assert bench.name == "sarsa"
    records = bench.run(True)
    assert len(records) == 2
    for record in records:
        assert record.unit == "decisions/s" and record.value > 0
        assert record.baseline == "numpy reference" and record.baseline_value
        assert record.ratio == pytest.approx(record.value / record.baseline_value)


# -- initiation sets (State.available) -------------------------------------------------------
def test_masked_choice_numba_equals_the_numpy_reference() -> None:
    from sopta_plugins.sarsa_lambda._kernels import _select, select_numpy

    rng = np.random.default_rng(7)
    for _ in range(2000):
        n_actions = int(rng.integers(1, 7))
        q = rng.integers(0, 3, size=(2, n_actions)).astype(float)  # many ties
        offered = rng.random(n_actions) < 0.6
        if not offered.any():
            offered[rng.integers(n_actions)] = True
        u = rng.random(2)
        epsilon = float(rng.choice([0.0, 0.5, 1.0]))
        fast = _select(q.reshape(-1), 1, n_actions, epsilon, u, 0, offered)
        reference = select_numpy(q, 1, epsilon, u, 0, offered)
        assert fast == reference
        assert offered[fast]


@BACKENDS
def test_only_offered_options_are_chosen_exploring_or_greedy(accelerate: bool) -> None:
    learner = build(n_states=2, n_actions=4, epsilon=1.0, accelerate=accelerate)
    offered = np.array([False, True, False, True])
    state = State(0, EMPTY, offered)
    chosen = {learner.begin_episode(state)}
    for _ in range(200):
        chosen.add(learner.step(0.0, 1, state))
    assert chosen == {1, 3}
    learner.q[0] = [10.0, 1.0, 9.0, 2.0]
    assert learner.greedy(state) == 3  # the best offered option, not the best option
    assert learner.greedy(s(0)) == 0


def test_every_option_offered_changes_no_number() -> None:
    plain, masked = build(n_states=3, n_actions=3, seed=4), build(n_states=3, n_actions=3, seed=4)
    every = np.ones(3, dtype=bool)
    rng = np.random.default_rng(0)
    for episode in range(20):
        a = plain.begin_episode(s(0))
        b = masked.begin_episode(State(0, EMPTY, every))
        assert a == b
        for _ in range(5):
            reward, winner = float(rng.normal()), int(rng.integers(3))
            assert plain.step(reward, 2, s(winner)) == masked.step(
                reward, 2, State(winner, EMPTY, every)
            )
        plain.end_episode(1.0, 1, s(0), terminated=episode % 2 == 0)
        masked.end_episode(1.0, 1, State(0, EMPTY, every), terminated=episode % 2 == 0)
    assert np.array_equal(plain.q, masked.q)


def test_a_malformed_mask_is_refused() -> None:
    learner = build(n_states=2, n_actions=3)
    with pytest.raises(sopta.SoptaError, match="boolean mask of 3 options"):
        learner.begin_episode(State(0, EMPTY, np.zeros(3, dtype=bool)))
    with pytest.raises(sopta.SoptaError, match="boolean mask of 3 options"):
        learner.greedy(State(0, EMPTY, np.ones(2, dtype=bool)))
