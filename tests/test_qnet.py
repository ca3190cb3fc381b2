"""The torch Q-network learner: lazy torch import, learning small known problems, SMDP targets,
target networks, determinism and safe persistence."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

import sopta
from sopta import BuildContext, State
from sopta.testing import FakeLearner
from sopta_plugins.qnet import QNetConfig

torch = pytest.importorskip("torch")

from sopta_plugins.qnet._learner import QNetLearner, normalize_features  # noqa: E402


def build(n_features: int = 4, n_actions: int = 2, seed: int = 0, **config: object) -> QNetLearner:
    cfg = QNetConfig(**config)  # type: ignore[arg-type]
    ctx = BuildContext(seed=seed, n_features=n_features, n_actions=n_actions)
    learner = sopta.get_registry().build("learner", cfg, ctx)
    assert isinstance(learner, QNetLearner)
    return learner


def chain_state(position: int, n: int = 4) -> State:
    """Activations of 4 units placed along the chain: minus the distance to each."""
    return State(position, -np.abs(np.arange(n) - position).astype(np.float64) - 1.0)


def weights(learner: QNetLearner) -> list[np.ndarray]:
    return [p.detach().numpy().copy() for p in learner.online.parameters()]


# -- torch is imported only when selected --------------------------------------------------
def test_the_plugin_imports_without_torch() -> None:
    code = (
        "import sys\n"
        "import sopta_plugins.qnet as plugin\n"
        "[spec] = plugin.sopta_learners()\n"
        "spec.config_model(hidden_sizes=[8])\n"
        "assert 'torch' not in sys.modules, 'torch was imported'\n"
        "print('ok')\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0 and "ok" in result.stdout, result.stderr


# -- learning ------------------------------------------------------------------------------
def test_learns_a_contextual_bandit() -> None:
    rewards = np.array([[1.0, 0.0, 0.2], [0.0, 0.1, 0.8], [0.3, 0.9, 0.0]])
    features = [
        np.array([-0.0, -3.0, -5.0]),
        np.array([-3.0, -0.0, -4.0]),
        np.array([-5.0, -4.0, 0.0]),
    ]
    learner = build(n_features=3, n_actions=3, seed=1, epsilon=1.0, learning_starts=32)
    rng = np.random.default_rng(0)
    for _ in range(800):
        context = int(rng.integers(3))
        action = learner.begin_episode(State(context, features[context]))
        learner.end_episode(
            rewards[context, action], 1, State(context, features[context]), terminated=True
        )
    for context in range(3):
        state = State(context, features[context])
        assert learner.greedy(state) == int(np.argmax(rewards[context]))
        np.testing.assert_allclose(learner.q_values(state), rewards[context], atol=0.1)


def _run_chain(learner: QNetLearner, episodes: int, rng: np.random.Generator) -> None:
    """Advance (option 0: k = 2 steps, reward 1 on leaving the last state) or cash out
    (option 1: k = 1, reward 0.6, ends the episode)."""
    for _ in range(episodes):
        position = int(rng.integers(4))
        action = learner.begin_episode(chain_state(position))
        while True:
            if action == 1:
                learner.end_episode(0.6, 1, chain_state(position), terminated=True)
                break
            if position == 3:
                learner.end_episode(1.0, 2, chain_state(position), terminated=True)
                break
            position += 1
            action = learner.step(0.0, 2, chain_state(position))


def test_learns_a_chain_with_smdp_discounting() -> None:
    """Q(s, advance) = gamma^(2 (3 - s)) = 0.531, 0.656, 0.81, 1 with gamma = 0.9 and k = 2:
    advancing beats cashing out (0.6) except at s = 0, which only gamma^k (not gamma) gets
    right (gamma^(3 - s) would give 0.729 > 0.6 at s = 0)."""
    learner = build(seed=2, gamma=0.9, epsilon=0.5, learning_starts=64, target_period=50)
    _run_chain(learner, 1500, np.random.default_rng(1))
    truth = 0.9 ** (2 * (3 - np.arange(4)))
    values = np.array([learner.q_values(chain_state(s)) for s in range(4)])
    np.testing.assert_allclose(values[:, 0], truth, atol=0.02)
    np.testing.assert_allclose(values[:, 1], 0.6, atol=0.02)
    assert [learner.greedy(chain_state(s)) for s in range(4)] == [1, 0, 0, 0]


# -- targets -------------------------------------------------------------------------------
def test_smdp_target_uses_gamma_to_the_duration_and_masks_the_goal() -> None:
    learner = build(gamma=0.5, learning_starts=2, batch_size=2, lr=1e-9, target_period=10**6)
    learner.begin_episode(chain_state(0))
    learner.step(1.0, 3, chain_state(1))
    x_next = torch.from_numpy(normalize_features(chain_state(1).features, "zscore"))
    with torch.no_grad():
        bootstrap = float(learner.target(x_next[None])[0].max())
    # the stored transition carries gamma^3 and a bootstrap mask of 1
    assert learner._buffer["discount"][0] == pytest.approx(0.125)
    assert learner._buffer["mask"][0] == 1.0
    learner.end_episode(2.0, 2, chain_state(2), terminated=True)
    assert learner._buffer["discount"][1] == pytest.approx(0.25)
    assert learner._buffer["mask"][1] == 0.0
    assert bootstrap != 0.0  # a random target net: the mask matters


def test_truncation_bootstraps_only_when_configured() -> None:
    for flag, mask in ((False, 0.0), (True, 1.0)):
        learner = build(bootstrap_on_truncation=flag)
        learner.begin_episode(chain_state(0))
        learner.end_episode(0.0, 1, chain_state(1), terminated=False)
        assert learner._buffer["mask"][0] == mask


def test_periodic_target_copies_and_polyak_averages() -> None:
    learner = build(learning_starts=8, batch_size=8, target_period=5)
    learner.begin_episode(chain_state(0))
    rng = np.random.default_rng(0)
    while learner.gradient_steps < 5:
        learner.step(float(rng.normal()), 1, chain_state(int(rng.integers(4))))
    for online, target in zip(
        learner.online.parameters(), learner.target.parameters(), strict=True
    ):
        torch.testing.assert_close(online, target, rtol=0, atol=0)
    learner.step(1.0, 1, chain_state(0))
    assert any(
        not torch.equal(o, t)
        for o, t in zip(learner.online.parameters(), learner.target.parameters(), strict=True)
    )

    polyak = build(learning_starts=8, batch_size=8, target_update="polyak", tau=0.25)
    polyak.begin_episode(chain_state(0))
    while polyak.gradient_steps == 0:
        before = [p.detach().clone() for p in polyak.target.parameters()]
        polyak.step(float(rng.normal()), 1, chain_state(int(rng.integers(4))))
    for old, new, online in zip(
        before, polyak.target.parameters(), polyak.online.parameters(), strict=True
    ):
        torch.testing.assert_close(new, 0.75 * old + 0.25 * online.detach())


# -- determinism ---------------------------------------------------------------------------
def test_same_seed_same_run_and_the_global_torch_generator_is_untouched() -> None:
    global_state = torch.random.get_rng_state()
    a = build(seed=7, learning_starts=16, batch_size=16)
    b = build(seed=7, learning_starts=16, batch_size=16)
    c = build(seed=8, learning_starts=16, batch_size=16)
    assert torch.equal(global_state, torch.random.get_rng_state())
    _run_chain(a, 60, np.random.default_rng(3))
    _run_chain(b, 60, np.random.default_rng(3))
    for wa, wb in zip(weights(a), weights(b), strict=True):
        np.testing.assert_array_equal(wa, wb)
    assert not np.array_equal(weights(a)[0], weights(c)[0])


# -- persistence ---------------------------------------------------------------------------
def test_save_load_round_trip_continues_identically(tmp_path: Path) -> None:
    config = dict(learning_starts=16, batch_size=16, buffer_size=64, target_period=7)
    original = build(seed=4, **config)
    _run_chain(original, 40, np.random.default_rng(5))  # the buffer has wrapped around
    original.begin_episode(chain_state(1))  # save mid-episode
    path = tmp_path / "qnet.npz"
    original.save(path)
    restored = build(seed=123, **config)
    restored.load(path)
    for wa, wb in zip(weights(original), weights(restored), strict=True):
        np.testing.assert_array_equal(wa, wb)
    rng = np.random.default_rng(9)
    for _ in range(50):
        state, reward = chain_state(int(rng.integers(4))), float(rng.normal())
        assert original.step(reward, 2, state) == restored.step(reward, 2, state)
    assert original.last_loss == restored.last_loss
    for wa, wb in zip(weights(original), weights(restored), strict=True):
        np.testing.assert_array_equal(wa, wb)


def test_corrupted_or_foreign_files_are_refused(tmp_path: Path) -> None:
    learner = build(learning_starts=4, batch_size=4)
    _run_chain(learner, 5, np.random.default_rng(0))
    good = tmp_path / "good.npz"
    learner.save(good)

    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(sopta.SoptaError, match="corrupted"):
        build().load(truncated)
    with pytest.raises(sopta.SoptaError, match="hidden_sizes"):
        build(hidden_sizes=(8,)).load(good)
    with pytest.raises(sopta.SoptaError, match="does not fit"):
        build(buffer_size=4, batch_size=4).load(good)
    foreign = tmp_path / "fake.npz"
    FakeLearner().save(foreign)
    with pytest.raises(sopta.SoptaError, match="'fake'"):
        build().load(foreign)
    with torch.no_grad():
        next(learner.online.parameters())[0, 0] = float("nan")
    poisoned = tmp_path / "nan.npz"
    learner.save(poisoned)
    with pytest.raises(sopta.SoptaError, match="non-finite"):
        build().load(poisoned)


# -- features, configuration and misuse ----------------------------------------------------
def test_zscore_normalisation_removes_scale_and_offset() -> None:
    a = -np.array([1.0, 4.0, 2.5, 9.0])
    z = normalize_features(a, "zscore")
    np.testing.assert_allclose(normalize_features(1000.0 * a - 3.0, "zscore"), z, rtol=1e-6)
    assert z.dtype == np.float32 and abs(float(z.mean())) < 1e-6
    assert float(z.std()) == pytest.approx(1.0, rel=1e-6)
    assert int(np.argmax(z)) == int(np.argmax(a))
    np.testing.assert_allclose(normalize_features(a, "scale", 2.0), a / 2.0)
    np.testing.assert_array_equal(normalize_features(np.full(3, -2.0), "zscore"), 0.0)


def test_misuse_is_reported() -> None:
    with pytest.raises(sopta.ConfigError, match="n_features"):
        sopta.get_registry().build("learner", QNetConfig(), BuildContext(n_actions=4))
    learner = build()
    with pytest.raises(sopta.SoptaError, match="expected \\(4,\\)"):
        learner.begin_episode(State(0, np.zeros(3)))
    with pytest.raises(sopta.SoptaError, match="before begin_episode"):
        learner.step(0.0, 1, chain_state(0))
    with pytest.raises(sopta.SoptaError, match="invalid torch device"):
        build(device="not-a-device")
    if not torch.cuda.is_available():
        with pytest.raises(sopta.SoptaError, match="CUDA is not available"):
            build(device="cuda")
    assert QNetLearner.needs_features is True


@pytest.mark.parametrize(
    "bad",
    [
        {"hidden_sizes": [0]},
        {"lr": 0.0},
        {"batch_size": 64, "buffer_size": 32},
        {"epsilon": 0.1, "epsilon_min": 0.5},
        {"tau": 1.5},
        {"loss": "l1"},
        {"hiden_sizes": [4]},
    ],
)
def test_bad_config_is_refused(bad: dict[str, object]) -> None:
    with pytest.raises(ValidationError):
        QNetConfig(**bad)  # type: ignore[arg-type]


def test_the_benchmark_runs_and_returns_sane_records() -> None:
    import sopta_plugins.qnet as qnet_plugin

    [bench] = qnet_plugin.sopta_benchmarks()  # the plugin's own hook
    assert bench.name == "qnet"
    records = bench.run(True)
    assert [r.unit for r in records] == ["decisions/s"] * 3
    assert all(r.value > 0 and r.spread is not None for r in records)
    assert records[0].baseline_value and records[0].baseline.startswith("minimal torch DQN")
    assert records[2].baseline is None  # the thread-count row states a rate, not a ratio


@pytest.mark.parametrize("device", ["cuda", "nonsense:0"])
def test_validate_builds_the_learner_and_refuses_a_device_it_cannot_use(
    device: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """`sopta validate` builds the learner (at the features' largest size), so a device this
    machine lacks is refused before any run, located in the config, not after exploration."""
    import torch

    from sopta._cli.main import main

    if device == "cuda" and torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    paper = Path(__file__).resolve().parents[1] / "configs" / "paper.yaml"
    override = f"agent.learner={{type: qnet, device: '{device}'}}"
    assert main(["validate", str(paper), "--set", override]) == 2
    err = capsys.readouterr().err
    assert "agent.learner: qnet: " in err and device in err and "Traceback" not in err
