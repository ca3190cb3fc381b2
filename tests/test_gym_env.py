"""The Gymnasium face of the laser world: registration, check_env, spaces, seeding, vector env."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import sopta  # noqa: E402
import sopta_plugins.laser_maze  # noqa: E402,F401 - registers the ids
from sopta_plugins.laser_maze.gym_env import ENV_IDS, LaserMazeEnv, LaserMazeVectorEnv  # noqa: E402
from sopta_plugins.laser_maze.world import LaserMazeConfig, LaserMazeWorld  # noqa: E402


@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_check_env_passes_without_warnings(env_id):
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gymnasium.make(env_id)  # with Gymnasium's PassiveEnvChecker and OrderEnforcing
        env.reset(seed=0)
        env.step(env.action_space.sample())
        check_env(env.unwrapped)
        check_env(gymnasium.make(env_id, render_mode="rgb_array").unwrapped)
        env.close()


def test_spaces_and_table_1_action_order():
    env = gymnasium.make("sopta/TMaze-v0")
    assert env.action_space == gymnasium.spaces.Discrete(4)
    space = env.observation_space
    assert space.shape == (180,) and space.dtype == np.float32
    assert np.all(space.low == 0.0) and np.all(space.high == 8.0)
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(info["pose"], [1.0, 5.0, 0.0])
    assert obs.dtype == np.float32 and obs.shape == (180,) and space.contains(obs)
    moves = {
        0: (0.025, 0.0),
        1: (-0.025, 0.0),
        2: (0.0, math.radians(9)),
        3: (0.0, -math.radians(9)),
    }
    for action, (dx, dtheta) in moves.items():
        env.reset(seed=0)
        obs, reward, terminated, truncated, info = env.step(action)
        np.testing.assert_allclose(info["pose"], [1.0 + dx, 5.0, dtheta], atol=1e-15)
        assert (
            reward == 0.0
            and terminated is False
            and truncated is False
            and info["collided"] is False
        )
        assert isinstance(reward, float)


def test_observations_are_fresh_and_match_the_world():
    env = gymnasium.make("sopta/TMaze-v0")
    first, _ = env.reset(seed=1)
    second, *_ = env.step(2)
    third, *_ = env.step(2)
    assert first is not second and second is not third
    second[:] = -1.0
    world = LaserMazeWorld()
    world.reset(np.random.default_rng(0))
    world.step(2)
    expected = world.step(2).observation
    np.testing.assert_array_equal(third, expected.astype(np.float32))


def test_reset_seed_seeds_random_starts_and_noise():
    def rollout(seed: int):
        env = gymnasium.make("sopta/TMaze-v0", random_start=True, laser={"noise_std": 0.02})
        obs, info = env.reset(seed=seed)
        out = [obs, info["pose"]]
        for action in [0, 2, 0, 3, 1]:
            obs, _, _, _, info = env.step(action)
            out += [obs, info["pose"]]
        return out

    a, b, c = rollout(7), rollout(7), rollout(8)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[1], c[1])


def test_reset_options_and_bad_arguments():
    env = gymnasium.make("sopta/TMaze-v0")
    _, info = env.reset(seed=0, options={"pose": [5.0, 2.0, 1.0]})
    np.testing.assert_array_equal(info["pose"], [5.0, 2.0, 1.0])
    with pytest.raises(sopta.SoptaError, match="unknown reset options"):
        env.reset(options={"start": 1})
    with pytest.raises(sopta.ConfigError, match="robot_radius"):
        gymnasium.make("sopta/TMaze-v0", robot_radius=-1.0)
    with pytest.raises(sopta.ConfigError, match="render_mode"):
        LaserMazeEnv(render_mode="human")


def test_module_qualified_id_and_map_keyword(tmp_path):
    env = gymnasium.make("sopta_plugins.laser_maze:sopta/TMaze-v0")
    assert isinstance(env.unwrapped, LaserMazeEnv)
    room = tmp_path / "room.yaml"
    room.write_text(
        "boundary: [[0, 0], [3, 0], [3, 2], [0, 2]]\n"
        "start: {x: 0.51, y: 1}\ngoal: {x: 2.5, y: 1}\n",
        encoding="utf-8",
    )
    env = gymnasium.make("sopta/LaserMaze-v0", map=str(room), max_steps=200)
    env.reset(seed=0)
    steps, terminated = 0, False
    while not terminated and steps < 200:
        _, reward, terminated, _, _ = env.step(0)
        steps += 1
    assert terminated and steps == 60  # from x = 0.51 to within 0.5 m of x = 2.5 in 25 mm steps
    assert reward == pytest.approx(0.1 * (1990.0 - 1000.0 * abs(0.51 + 60 * 0.025 - 2.5)))
    assert gymnasium.make("sopta/PlusMaze-v0").unwrapped.world.geometry.name == "plusmaze"
    frame = gymnasium.make("sopta/Office-v0", render_mode="rgb_array")
    frame.reset(seed=0)
    image = frame.render()
    assert image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8


# -- the vector env --------------------------------------------------------------------------
def test_make_vec_uses_the_batched_env():
    vec = gymnasium.make_vec("sopta/TMaze-v0", num_envs=8, vectorization_mode="vector_entry_point")
    assert isinstance(vec, LaserMazeVectorEnv)
    obs, info = vec.reset(seed=0)
    assert obs.shape == (8, 180) and obs.dtype == np.float32 and vec.observation_space.contains(obs)
    assert info["pose"].shape == (8, 3)
    assert vec.single_action_space == gymnasium.spaces.Discrete(4)
    obs2, rewards, terminated, truncated, info = vec.step(vec.action_space.sample())
    assert obs2 is not obs and rewards.shape == terminated.shape == truncated.shape == (8,)


@pytest.mark.parametrize("accelerate", [True, False])
def test_vector_env_matches_single_worlds_step_for_step(accelerate):
    n = 6
    vec = LaserMazeVectorEnv(num_envs=n, max_steps=40, accelerate=accelerate)
    obs, _ = vec.reset(seed=0)
    worlds = [LaserMazeWorld(LaserMazeConfig(max_steps=40)) for _ in range(n)]
    for world in worlds:
        world.reset(np.random.default_rng(0))
    np.testing.assert_array_equal(obs[0], worlds[0].observe().astype(np.float32))
    actions = np.random.default_rng(1).integers(0, 4, (40, n))
    for row in actions:
        obs, rewards, terminated, truncated, info = vec.step(row)
        for r, world in enumerate(worlds):
            result = world.step(int(row[r]))
            np.testing.assert_array_equal(info["pose"][r], world.pose)
            np.testing.assert_array_equal(obs[r], result.observation.astype(np.float32))
            assert rewards[r] == pytest.approx(result.reward, abs=1e-9)
            assert (terminated[r], truncated[r], info["collided"][r]) == (
                result.terminated,
                result.truncated,
                result.collided,
            )
    assert truncated.all()


def test_vector_env_autoresets_on_the_next_step():
    vec = LaserMazeVectorEnv(num_envs=3, max_steps=2)
    first, _ = vec.reset(seed=0)
    vec.step(np.zeros(3, dtype=np.int64))
    _, rewards, terminated, truncated, _ = vec.step(np.zeros(3, dtype=np.int64))
    assert truncated.all() and not terminated.any() and np.all(rewards == pytest.approx(0.1 * 50.0))
    obs, rewards, terminated, truncated, info = vec.step(np.ones(3, dtype=np.int64))  # ignored
    np.testing.assert_array_equal(obs, first)
    np.testing.assert_array_equal(info["pose"], np.tile([1.0, 5.0, 0.0], (3, 1)))
    assert not rewards.any() and not terminated.any() and not truncated.any()
    with pytest.raises(sopta.SoptaError, match="actions must be"):
        vec.step(np.zeros(2, dtype=np.int64))
    with pytest.raises(sopta.SoptaError, match=r"0\.\.3"):
        vec.step(np.full(3, 4))


def test_vector_env_seeding_and_partial_reset():
    def starts(seed: int) -> np.ndarray:
        vec = LaserMazeVectorEnv(num_envs=5, random_start=True)
        return vec.reset(seed=seed)[1]["pose"]

    np.testing.assert_array_equal(starts(3), starts(3))
    assert not np.array_equal(starts(3), starts(4))
    vec = LaserMazeVectorEnv(num_envs=4, random_start=True)
    _, info = vec.reset(seed=0)
    mask = np.array([True, False, False, True])
    _, again = vec.reset(options={"reset_mask": mask})
    np.testing.assert_array_equal(again["pose"][~mask], info["pose"][~mask])
    assert not np.array_equal(again["pose"][mask], info["pose"][mask])


def test_sim_benchmark_quick_run_returns_sane_records():
    records = sopta.get_registry().benchmarks()["sim"].spec.run(True)
    by_name = {r.name: r for r in records}
    scan = by_name["scan tmaze, numba"]
    vectorised = "shapely vectorised (180 rays at once)"
    assert scan.unit == "scans/s" and scan.value > 0 and scan.baseline == vectorised
    assert scan.ratio == pytest.approx(scan.value / scan.baseline_value)
    assert scan.spread is not None and scan.spread[0] <= scan.value <= scan.spread[1]
    assert by_name[f"scan tmaze, {vectorised}"].baseline == "shapely per-ray loop"
    assert by_name["max |range - shapely range|"].value < 1e-6
    assert by_name["max |vectorised - per-ray shapely range|"].value < 1e-9
    assert any(r.name.startswith("scan 1012 segments") for r in records)
    assert by_name["vector env, 64 robots"].unit == "robot-steps/s"
    for record in records:
        assert np.isfinite(record.value) and record.value >= 0
