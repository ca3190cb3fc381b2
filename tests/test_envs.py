"""sopta.envs: any world plugin as a Gymnasium env (and vector env), and an experiment's
options as an SMDP env; check_env with warnings as errors; SB3 learners on both."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import fake_plugin  # noqa: E402
import sopta  # noqa: E402
import sopta.envs  # noqa: E402
from sopta.envs import OptionsEnv, WorldEnv, WorldVectorEnv  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SOPTA_YAML = ROOT / "configs" / "sopta.yaml"
#: a short exploration, so that building the features takes about a second
#: and sopta.yaml's agent over the winner (these tests are of the winner's env; the place
#: model's is test_options_env_honours_the_conditions_place_model)
SHORT = (
    "agent.explorer.steps=3000",
    "agent.explorer.min_coverage=0.0",
    "agent.places=null",
    "agent.places_refit_every=null",
)


def _corridor_env(**kwargs):  # type: ignore[no-untyped-def]
    """A third-party world (the kit's corridor, from tests/fake_plugin.py) through the adapter."""
    return WorldEnv("corridor", registry=fake_plugin.registry(), **kwargs)


if "test/Corridor-v0" not in gymnasium.registry:
    gymnasium.register(id="test/Corridor-v0", entry_point=_corridor_env)


def test_import_sopta_does_not_import_gymnasium() -> None:
    code = "import sys, sopta, sopta.testing; assert 'gymnasium' not in sys.modules"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


# -- any world --------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", ["sopta-world/laser_maze-v0", "test/Corridor-v0"])
def test_world_env_passes_check_env_without_warnings(env_id: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gymnasium.make(env_id)  # with Gymnasium's PassiveEnvChecker and OrderEnforcing
        env.reset(seed=0)
        env.step(env.action_space.sample())
        check_env(env.unwrapped)
        for mode in env.unwrapped.metadata["render_modes"]:
            check_env(gymnasium.make(env_id, render_mode=mode).unwrapped)


def test_every_world_plugin_has_an_id() -> None:
    ids = set(gymnasium.registry)
    for name in sopta.get_registry().components("world"):
        assert sopta.envs.world_env_id(name) in ids
    assert sopta.envs.register_envs(fake_plugin.registry()) == ["sopta-world/corridor-v0"]
    env = gymnasium.make("sopta-world/corridor-v0", registry=fake_plugin.registry(), length=4)
    assert env.unwrapped.world.length == 4


@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_world_env_is_the_laser_worlds_own_env_step_for_step(noise: float) -> None:
    import sopta_plugins.laser_maze.gym_env  # noqa: F401 - the hand-written env, for reference

    generic = gymnasium.make(
        "sopta-world/laser_maze-v0", map="plusmaze", laser={"noise_std": noise}
    )
    own = gymnasium.make("sopta/PlusMaze-v0", laser={"noise_std": noise})
    # the hand-written env adds the noise to float32 ranges, the adapter to float64 ones and
    # rounds once: the same readings to one float32 rounding
    same = np.testing.assert_array_equal if noise == 0 else _within_a_rounding
    assert generic.observation_space == own.observation_space
    assert generic.action_space == own.action_space
    for seed in (0, 1):
        a, info_a = generic.reset(seed=seed, options={"random_start": True})
        b, info_b = own.reset(seed=seed, options={"random_start": True})
        same(a, b)
        np.testing.assert_array_equal(info_a["pose"], info_b["pose"])
        for action in np.random.default_rng(seed).integers(0, 4, 200):
            a_out, b_out = generic.step(action), own.step(action)
            same(a_out[0], b_out[0])
            assert a_out[1:4] == b_out[1:4]
            assert a_out[4]["collided"] == b_out[4]["collided"]
            np.testing.assert_array_equal(a_out[4]["pose"], b_out[4]["pose"])
            if a_out[2] or a_out[3]:
                break


def _within_a_rounding(a: np.ndarray, b: np.ndarray) -> None:
    np.testing.assert_allclose(a, b, rtol=2.0**-23, atol=0)


def test_world_env_reset_options_spaces_and_bad_arguments() -> None:
    env = gymnasium.make("sopta-world/laser_maze-v0")
    assert env.observation_space == gymnasium.spaces.Box(0.0, 8.0, (180,), np.float32)
    _, info = env.reset(seed=0, options={"pose": [5.0, 2.0, 1.0]})
    np.testing.assert_array_equal(info["pose"], [5.0, 2.0, 1.0])
    with pytest.raises(sopta.SoptaError, match="unknown reset options"):
        env.reset(options={"start": 1})
    corridor = gymnasium.make("test/Corridor-v0")
    assert corridor.unwrapped.metadata["render_modes"] == []  # the corridor cannot draw
    with pytest.raises(sopta.SoptaError, match="takes no pose"):
        corridor.reset(options={"pose": [1.0, 0.0, 0.0]})
    with pytest.raises(sopta.ConfigError, match="render_mode"):
        _corridor_env(render_mode="rgb_array")
    with pytest.raises(sopta.ConfigError, match="robot_radius"):
        gymnasium.make("sopta-world/laser_maze-v0", robot_radius=-1.0)
    with pytest.raises(sopta.ConfigError, match="map"):
        gymnasium.make("sopta-world/laser_maze-v0", map="no_such_map")
    with pytest.raises(sopta.PluginError, match="unknown world type 'nowhere'; known: laser_maze"):
        WorldEnv("nowhere")
    with pytest.raises(sopta.ConfigError, match="takes no config"):
        WorldEnv(sopta.testing.FakeWorld(), length=3)


def test_a_sensor_without_finite_bounds_is_refused() -> None:
    world = sopta.testing.FakeWorld()
    world.sensor.max_value = float("inf")
    with pytest.raises(sopta.SoptaError, match="finite readings bounds"):
        WorldEnv(world)


def test_world_vector_env_matches_single_envs_and_autoresets() -> None:
    vec = gymnasium.make_vec(
        "sopta-world/laser_maze-v0",
        num_envs=3,
        vectorization_mode="vector_entry_point",
        max_steps=30,
        random_start=True,
    )
    assert isinstance(vec, WorldVectorEnv)
    singles = [gymnasium.make("sopta-world/laser_maze-v0", max_steps=30) for _ in range(3)]
    obs, _ = vec.reset(seed=5)
    assert obs.shape == (3, 180) and obs.dtype == np.float32
    for i, env in enumerate(singles):
        first, _ = env.reset(seed=5 + i, options={"random_start": True})
        np.testing.assert_array_equal(obs[i], first)
    actions = np.random.default_rng(0).integers(0, 4, (30, 3))
    for row in actions:
        obs, rewards, terminated, truncated, _ = vec.step(row)
        for i, env in enumerate(singles):
            o, r, te, tr, _ = env.step(row[i])
            np.testing.assert_array_equal(obs[i], o)
            assert (rewards[i], terminated[i], truncated[i]) == (r, te, tr)
    assert truncated.all()
    _, rewards, terminated, truncated, _ = vec.step(np.zeros(3, dtype=np.int64))
    assert not rewards.any() and not terminated.any() and not truncated.any()  # NEXT_STEP reset
    with pytest.raises(sopta.ConfigError, match="num_envs"):
        WorldVectorEnv(num_envs=0)
    with pytest.raises(sopta.ConfigError, match="registered world type"):
        WorldVectorEnv(num_envs=2, world=sopta.testing.FakeWorld())


# -- the options as an SMDP -------------------------------------------------------------------
@pytest.fixture(scope="module")
def options_env() -> OptionsEnv:
    return OptionsEnv(SOPTA_YAML, condition="options", overrides=SHORT)


@pytest.mark.parametrize("observation", ["winner", "activations"])
def test_options_env_passes_check_env_without_warnings(observation: str) -> None:
    env = gymnasium.make(
        "sopta/Options-v0",
        config=str(SOPTA_YAML),
        condition="options",
        overrides=list(SHORT),
        observation=observation,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset(seed=0)
        env.step(env.action_space.sample())
        check_env(env.unwrapped)


def test_options_env_spaces_rewards_and_durations(options_env: OptionsEnv) -> None:
    env = options_env
    assert env.action_space == gymnasium.spaces.Discrete(4)
    assert env.observation_space == gymnasium.spaces.Discrete(40)  # the GNG's max_nodes
    assert env.option_names[0].startswith("tf-ahead-then-")  # TF, then sopta.yaml's climber
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs) and info["action_mask"].all()
    assert obs == env.agent.features.winner(env.agent.world.observe())
    total, decisions = 0, 0
    rng = np.random.default_rng(0)
    while True:
        obs, reward, terminated, truncated, info = env.step(int(rng.integers(0, 4)))
        decisions += 1
        total += info["duration"]
        assert info["duration"] >= 1 and info["episode_steps"] == total
        assert obs == env.agent.features.winner(env.agent.world.observe())
        if terminated or truncated:
            break
        assert reward <= 0.0  # before the last step only collisions are rewarded (-5 each)
    assert total <= 2000 and decisions < total  # options last more than one step
    with pytest.raises(sopta.SoptaError, match="call reset"):
        env.step(0)
    env.reset(seed=3)
    with pytest.raises(sopta.SoptaError, match=r"option 0\.\.3"):
        env.step(4)


def test_the_reward_is_the_options_discounted_return() -> None:
    # primitives: each option is one step, so the return of the last one is the last reward,
    # and with options the world's rewards inside an option are discounted by gamma per step
    env = OptionsEnv(
        SOPTA_YAML, condition="options", overrides=(*SHORT, "agent.world.max_steps=40")
    )
    env.reset(seed=0)
    world_rewards: list[float] = []
    step = env.agent.world.step

    def recording(action: int) -> sopta.Step:
        result = step(action)
        world_rewards.append(result.reward)
        return result

    env.agent.world.step = recording  # type: ignore[method-assign]
    while True:
        world_rewards.clear()
        _, reward, terminated, truncated, info = env.step(0)
        assert info["duration"] == len(world_rewards)
        expected = sum(r * env.gamma**i for i, r in enumerate(world_rewards))
        assert reward == pytest.approx(expected, rel=1e-12)
        if terminated or truncated:
            break
    assert env.gamma == 0.999 and world_rewards[-1] != 0.0


def test_sarsa_through_the_env_is_sopta_run(tmp_path: Path) -> None:
    """The env is the run: sopta's own SARSA(lambda), driven through the env for the run's
    episodes, ends with the very policy ``sopta run`` saved (same features, seeds, rewards,
    durations and initiation sets)."""
    from sopta._config.models import load_experiment
    from sopta._experiment.driver import run_experiment

    config = tmp_path / "tiny.yaml"
    config.write_text(
        f"extends: {SOPTA_YAML}\nname: tiny\nruns: 2\nepisodes: 4\n"
        "runner: {type: local, workers: 1}\nevaluation: {greedy: false}\n"
        "agent:\n  explorer: {steps: 3000, min_coverage: 0.0}\n"
        "conditions: {primitive: null}\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    run_experiment(load_experiment(config), out, quiet=True)
    run = 1
    env = OptionsEnv(config, run=run)
    learner = env.agent.learner
    steps = []
    for _ in range(4):
        obs, info = env.reset()
        action = learner.begin_episode(_state(obs, info))
        while True:
            obs, reward, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                learner.end_episode(
                    reward, info["duration"], _state(obs, info), terminated=terminated
                )
                break
            action = learner.step(reward, info["duration"], _state(obs, info))
        steps.append(info["episode_steps"])
    learner.save(tmp_path / "policy.npz")
    ours, _ = sopta.load_state(tmp_path / "policy.npz", kind="learner")
    theirs, _ = sopta.load_state(
        out / "conditions" / "options" / f"run-{run}" / "policy.npz", kind="learner"
    )
    assert set(ours) == set(theirs)
    for key in ours:
        np.testing.assert_array_equal(ours[key], theirs[key])
    logged = (out / "conditions" / "options" / f"run-{run}" / "episodes.csv").read_text()
    header, *rows = logged.strip().splitlines()
    column = header.split(",").index("steps")
    assert steps == [int(row.split(",")[column]) for row in rows]


def _state(obs: object, info: dict) -> sopta.State:  # type: ignore[type-arg]
    mask = info["action_mask"]
    return sopta.State(int(obs), np.zeros(0), None if mask.all() else mask)  # type: ignore[call-overload]


def test_options_env_is_deterministic_and_seeds_differ() -> None:
    def rollout(seed: int | None) -> list[tuple[int, float, int]]:
        env = OptionsEnv(
            SOPTA_YAML,
            condition="options",
            overrides=(*SHORT, "agent.world.random_start=true"),
            seed=seed,
        )
        out = []
        for _episode in range(2):
            obs, _ = env.reset()
            for action in (0, 2, 0, 3):
                obs, reward, terminated, truncated, info = env.step(action)
                out.append((int(obs), reward, info["duration"]))
                if terminated or truncated:
                    break
        return out

    assert rollout(None) == rollout(0)  # sopta.yaml's seed is 0
    assert rollout(0) != rollout(1)


def test_activations_observation_and_masks() -> None:
    env = OptionsEnv(SOPTA_YAML, condition="options", overrides=SHORT, observation="activations")
    obs, _ = env.reset(seed=0)
    n = env.agent.features.n_units
    assert obs.shape == (n,) and obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert int(np.argmax(obs)) == env.agent.features.winner(env.agent.world.observe())
    # block_self_loops: an option that ends where it started is not offered there again
    seen_blocked = False
    for _ in range(30):
        before = int(np.argmax(obs))
        obs, _, terminated, truncated, info = env.step(1)  # back: into the wall at the start
        if int(np.argmax(obs)) == before and not info["action_mask"][1]:
            seen_blocked = True
            assert info["action_mask"].any()
            np.testing.assert_array_equal(env.action_masks(), info["action_mask"])
            break
        if terminated or truncated:
            break
    assert seen_blocked


def test_options_env_bad_arguments(tmp_path: Path) -> None:
    with pytest.raises(sopta.ConfigError, match="conditions primitive, options; pass condition"):
        OptionsEnv(SOPTA_YAML, overrides=SHORT)
    with pytest.raises(sopta.ConfigError, match="no condition 'optoins'"):
        OptionsEnv(SOPTA_YAML, condition="optoins", overrides=SHORT)
    with pytest.raises(
        sopta.ConfigError, match="observation must be one of winner, activations, place"
    ):
        OptionsEnv(SOPTA_YAML, condition="options", overrides=SHORT, observation="plaec")
    with pytest.raises(sopta.ConfigError, match="run must be"):
        OptionsEnv(SOPTA_YAML, condition="options", overrides=SHORT, run=-1)
    bad = tmp_path / "bad.yaml"
    bad.write_text("runs: 0\n", encoding="utf-8")
    with pytest.raises(sopta.ConfigError, match=r"bad\.yaml"):
        OptionsEnv(bad)


def test_a_custom_state_observation_is_the_hook_for_new_levels(options_env: OptionsEnv) -> None:
    class Parity(sopta.envs.StateObservation):
        name = "parity"

        def space(self, agent):  # type: ignore[no-untyped-def]
            return gymnasium.spaces.Discrete(2)

        def observe(self, agent, ctx):  # type: ignore[no-untyped-def]
            return np.int64(ctx.winner % 2)

    env = OptionsEnv(SOPTA_YAML, condition="options", overrides=SHORT, observation=Parity())
    obs, _ = env.reset(seed=0)
    assert env.observation_space == gymnasium.spaces.Discrete(2) and obs in (0, 1)


# -- Stable-Baselines3 on both envs -----------------------------------------------------------
@pytest.fixture
def one_torch_thread():  # type: ignore[no-untyped-def]
    """SB3's tiny networks on one thread: on a shared machine more threads only contend."""
    torch = pytest.importorskip("torch")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def test_sb3_dqn_trains_on_a_world_env(one_torch_thread: None) -> None:
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gymnasium.make("sopta-world/laser_maze-v0", max_steps=50)
    sb3_check_env(env.unwrapped)
    model = sb3.DQN("MlpPolicy", env, learning_starts=20, buffer_size=200, seed=0, device="cpu")
    model.learn(total_timesteps=120)
    assert model.num_timesteps == 120 and model._n_updates > 0
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(int(action))


def test_sb3_learners_on_the_options_env(options_env: OptionsEnv, one_torch_thread: None) -> None:
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    sb3_check_env(options_env)
    dqn = sb3.DQN(
        "MlpPolicy", options_env, learning_starts=10, buffer_size=100, seed=0, device="cpu"
    )
    dqn.learn(total_timesteps=40)
    assert dqn.num_timesteps == 40 and dqn._n_updates > 0
    env = OptionsEnv(SOPTA_YAML, condition="options", overrides=SHORT, observation="activations")
    ppo = sb3.PPO("MlpPolicy", env, n_steps=16, batch_size=8, n_epochs=1, seed=0, device="cpu")
    ppo.learn(total_timesteps=16)
    assert ppo.num_timesteps == 16
    action, _ = ppo.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(int(action))


def test_the_comparison_script_gives_both_learners_the_same_primitive_budget(
    tmp_path: Path, one_torch_thread: None
) -> None:
    pytest.importorskip("stable_baselines3")
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "sb3_vs_sarsa", ROOT / "scripts" / "sb3_vs_sarsa.py"
    )
    assert spec is not None and spec.loader is not None
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    overrides = [f"--override={o}" for o in (*SHORT, "agent.world.max_steps=300")]
    result = script.main(
        ["--runs", "1", "--episodes", "2", *overrides, "--json", str(tmp_path / "r.json")]
    )
    (row,) = result["rows"]
    sarsa, dqn = row["sarsa"], row["dqn"]
    assert sarsa["episodes"] == 2 and 2 <= sarsa["steps"] <= 600
    # DQN stops at the first decision that reaches SARSA's budget: it overshoots by less than
    # one option
    assert sarsa["steps"] <= dqn["steps"] < sarsa["steps"] + 300
    assert "| SB3 DQN | 1 |" in script.table(result["rows"])


def test_options_env_honours_the_conditions_place_model() -> None:
    """With agent.places the env's state is the place, fitted as sopta run fits it: the
    observation is Discrete(n_places), the masks and rules are over places, and info says
    the place and the view."""
    overrides = (
        *SHORT,
        "agent.places={type: history}",
        "agent.place_exploration_episodes=2",
        "agent.world.max_steps=300",
    )
    env = OptionsEnv(SOPTA_YAML, condition="options", overrides=overrides)
    places = env.agent.places
    assert places is not None and env.observation_kind.name == "place"
    assert env.observation_space == gymnasium.spaces.Discrete(places.n_places)
    assert places.n_places != env.agent.features.max_units  # the places, not the views
    observation, info = env.reset(seed=0)
    assert observation == info["place"] and 0 <= info["view"] < env.agent.features.max_units
    observation, _, _, _, info = env.step(0)
    assert observation == info["place"] and env.observation_space.contains(observation)
    with pytest.raises(sopta.ConfigError, match="place model"):
        OptionsEnv(SOPTA_YAML, condition="options", overrides=SHORT, observation="place")
