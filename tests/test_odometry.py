"""Odometry and motor noise: what the robot knows of its motion, and the error it does not."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sopta
from sopta import DeadReckoning, integrate_motions
from sopta.testing import FakeFeatureLearner, FakeLearner, FakeWorld, check_world
from sopta_plugins.control_laws import TrajectoryFollowing
from sopta_plugins.laser_maze import LaserMazeConfig, LaserMazeWorld

#: configs/sopta.yaml's motor (docs/world.md, "Motor noise and odometry")
NOISE = {"translation": 0.03, "rotation": 0.05}


def _world(noise: dict[str, float] | None = None, seed: int = 0) -> LaserMazeWorld:
    return LaserMazeWorld(LaserMazeConfig(motion_noise=noise or {}), seed=seed)


def _in_start_frame(start: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``pose`` seen from ``start``: what exact odometry would read."""
    dx, dy = pose[0] - start[0], pose[1] - start[1]
    c, s = math.cos(start[2]), math.sin(start[2])
    dtheta = (pose[2] - start[2] + math.pi) % (2 * math.pi) - math.pi
    return np.array([c * dx + s * dy, -s * dx + c * dy, dtheta])


def test_dead_reckoning_integrates_like_its_reference_one_motion_at_a_time() -> None:
    motion = np.array([[0.025, 0.0], [-0.025, 0.0], [0.0, 0.157], [0.0, -0.157], [0.1, 0.3]])
    rng = np.random.default_rng(3)
    reckoning = DeadReckoning(motion)
    actions = rng.integers(0, len(motion), 700)
    for k, action in enumerate(actions.tolist()):
        reckoning.add(action)
        if k % 97 == 0:  # reading in the middle must not change what follows
            reckoning.pose  # noqa: B018
    expected = integrate_motions(np.zeros(3), motion[actions])
    got = reckoning.pose
    assert np.allclose(got[:2], expected[:2], atol=1e-9)
    assert abs((got[2] - expected[2] + math.pi) % (2 * math.pi) - math.pi) < 1e-9
    reckoning.reset()
    assert np.array_equal(reckoning.pose, np.zeros(3))
    with pytest.raises(sopta.SoptaError, match=r"\(n_actions, 2\)"):
        DeadReckoning(np.zeros((4, 3)))


def test_without_noise_the_odometry_is_the_true_motion_seen_from_the_start() -> None:
    world = _world()
    rng = np.random.default_rng(1)
    world.reset(rng, random_start=True)
    start = world.pose
    assert np.array_equal(world.odometry, np.zeros(3))
    collisions = 0
    for action in rng.integers(0, 4, 1500).tolist():
        step = world.step(action)
        collisions += step.collided
        if step.done:
            break
        assert np.allclose(world.odometry, _in_start_frame(start, world.pose), atol=1e-9)
    assert collisions > 0  # the walk hit walls, and the bumper kept the estimate right


def test_with_noise_the_odometry_drifts_from_the_truth_and_is_seeded() -> None:
    def walk(seed: int) -> tuple[np.ndarray, np.ndarray]:
        world = _world(NOISE)
        world.reset(np.random.default_rng(seed))
        start = world.pose
        for _ in range(30):  # a square-ish path: ahead, then turn
            for _ in range(20):
                world.move(0)
            for _ in range(5):
                world.move(2)
        return world.odometry, _in_start_frame(start, world.pose)

    odometry, truth = walk(5)
    again, truth_again = walk(5)
    assert np.array_equal(odometry, again) and np.array_equal(truth, truth_again)
    _, other_truth = walk(6)
    assert not np.allclose(truth, other_truth)
    # the robot does not know where it really is: its own estimate is off by the motor's error
    assert np.hypot(*(odometry[:2] - truth[:2])) > 1e-3


def test_the_motor_error_has_the_configured_size() -> None:
    """Each primitive's real motion is its command times (1 + e), e ~ N(0, share)."""
    world = _world(NOISE, seed=2)
    rng = np.random.default_rng(0)
    ratios: dict[int, list[float]] = {0: [], 2: []}
    world.reset(rng)
    while len(ratios[0]) < 3000:
        world.place(np.array([5.0, 5.0, 0.0]))  # the top corridor's middle: room to move
        world.reset(rng, pose=np.array([5.0, 5.0, 0.0]))
        before = world.pose
        _, collided = world.move(0)
        assert not collided
        ratios[0].append((world.pose[0] - before[0]) / 0.025)
        before = world.pose
        world.move(2)
        ratios[2].append((world.pose[2] - before[2]) / math.radians(9.0))
    forward, turn = np.array(ratios[0]), np.array(ratios[2])
    # 3000 draws: the sample standard deviation is within 5% of the true one (about 4 sigma)
    assert abs(forward.mean() - 1.0) < 0.003 and 0.0285 < forward.std() < 0.0315
    assert abs(turn.mean() - 1.0) < 0.005 and 0.0475 < turn.std() < 0.0525


def test_a_noise_free_world_draws_from_the_reset_generator_as_before() -> None:
    # the paper's config (no motor noise) must give the numbers it gave before odometry
    world = _world()
    rng, reference = np.random.default_rng(9), np.random.default_rng(9)
    world.reset(rng)
    reference.integers(0, 2**63, size=2)
    assert rng.random() == reference.random()
    noisy = _world(NOISE)
    rng, reference = np.random.default_rng(9), np.random.default_rng(9)
    noisy.reset(rng)
    reference.integers(0, 2**63, size=2)
    assert rng.random() != reference.random()  # the motor's stream is drawn too


def test_the_laser_maze_passes_the_kit_with_the_motor_noise_on() -> None:
    # a look ahead predicts the command and an inverse undoes the command: with the motor's
    # error, neither matches the move exactly any more, and nothing else breaks
    results = check_world("laser_maze", {"motion_noise": NOISE}, steps=200, on_fail="return")
    failed = {r.check for r in results if r.status == "failed"}
    assert failed == {"check_world_peek_changes_nothing", "check_world_inverse_action_undoes"}
    assert {r.check: r.status for r in results}["check_world_odometry"] == "passed"


class PoseAsOdometry(FakeWorld):
    """A broken world: its 'odometry' is the simulator's pose."""

    def reset(self, rng: np.random.Generator, *, random_start: bool = False) -> np.ndarray:
        super().reset(rng, random_start=random_start)
        self._pose[0] = 2.0
        return self.observe()

    @property
    def odometry(self) -> np.ndarray:
        return self.pose


class NeverResets(FakeWorld):
    """A broken world: the estimate carries over from one episode to the next."""

    def reset(self, rng: np.random.Generator, *, random_start: bool = False) -> np.ndarray:
        kept = self._odometry.copy()
        observation = super().reset(rng, random_start=random_start)
        self._odometry = kept + 1.0
        return observation


@pytest.mark.parametrize(
    ("world", "fragment"),
    [(PoseAsOdometry, "equals the simulator's pose"), (NeverResets, "starts at (0, 0, 0)")],
)
def test_the_kit_catches_a_world_whose_odometry_is_wrong(world: type, fragment: str) -> None:
    with pytest.raises(AssertionError, match="check_world_odometry") as caught:
        check_world(lambda ctx: world(), steps=30)
    assert fragment in str(caught.value)


class OdometryPlaces(sopta.PlaceModel):
    """A place model that only records what the core tells it."""

    uses_odometry = True

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []

    @property
    def n_places(self) -> int:
        return 40

    def reset(self, view: int, observation: np.ndarray, odometry: np.ndarray) -> int:
        self.seen = [odometry]
        return view

    def step(self, option: int, view: int, observation: np.ndarray, odometry: np.ndarray) -> int:
        self.seen.append(odometry)
        return view

    def predict_views(self, option: int) -> np.ndarray:
        return np.full(40, 1 / 40)


def test_an_episode_records_the_odometry_and_hands_it_to_a_place_model_that_uses_it() -> None:
    world = _world(NOISE, seed=4)
    poses = [world.sample_free_pose(np.random.default_rng(k)) for k in range(40)]
    features = FakeFeatureLearner(np.stack([world.place(p) for p in poses]))
    options: list[sopta.Option] = [
        sopta.ControlLawOption(a, name, [TrajectoryFollowing(max_steps=60)])
        for a, name in enumerate(world.action_names)
    ]
    places = OdometryPlaces()
    agent = sopta.Agent(
        world=world,
        features=features,
        learner=FakeLearner(action=0, gamma=0.99),
        options=options,
        places=places,
    )
    record = sopta.run_episode(agent, np.random.default_rng(0), views=True, learn=False)
    episode = record.views
    assert episode is not None and episode.executions >= 2
    assert episode.odometry.shape == (episode.executions + 1, 3)
    assert np.array_equal(episode.odometry[0], np.zeros(3))
    # what the place model was told is what was recorded, distinctive state by state
    assert np.array_equal(np.stack(places.seen), episode.odometry)
    assert np.abs(episode.odometry[1:, :2]).max() > 0.05  # the robot moved, and knows it


def test_a_view_episode_refuses_odometry_of_the_wrong_shape() -> None:
    with pytest.raises(sopta.SoptaError, match="odometry of shape"):
        sopta.ViewEpisode(
            views=np.array([0, 1]),
            options=np.array([0]),
            steps=np.array([3]),
            observations=np.zeros((2, 0)),
            odometry=np.zeros((1, 3)),
        )


def test_the_vector_env_refuses_motor_noise() -> None:
    pytest.importorskip("gymnasium")
    from sopta_plugins.laser_maze.gym_env import LaserMazeVectorEnv

    with pytest.raises(sopta.ConfigError, match="motion_noise is not supported"):
        LaserMazeVectorEnv(num_envs=2, motion_noise=NOISE)
