"""The ``laplacian`` feature learner (issue 16, item 3): a graph-drawing encoding of the scan
learned from the walk's order, with a GNG or SOM on top (docs/features.md)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

import sopta
from sopta.testing import FakeWorld, check_feature_learner
from sopta_plugins.laplacian import LaplacianConfig, LaplacianFeatures
from sopta_plugins.laplacian._encoder import same_segment_pairs
from sopta_plugins.random_walk import RandomWalkConfig, RandomWalkExplorer

SMALL = {"encoder_samples": 100, "basis": 32, "dims": 4}


def line_walk(n_states: int, steps: int, seed: int, *, ring: bool = False) -> np.ndarray:
    """A random walk over ``n_states`` states in a line (or a ring), one step left or right at
    a time, as one-hot observations in order."""
    rng = np.random.default_rng(seed)
    state, states = 0, []
    for _ in range(steps):
        states.append(state)
        state += int(rng.choice([-1, 1]))
        state = state % n_states if ring else min(max(state, 0), n_states - 1)
    return np.eye(n_states)[states]


def fitted(
    samples: np.ndarray, segments: tuple[int, ...] = (), **config: object
) -> LaplacianFeatures:
    c = LaplacianConfig.model_validate(
        {"encoder_samples": len(samples), "quantizer": {"type": "gng", "max_nodes": 4}, **config}
    )
    learner = LaplacianFeatures(c, samples.shape[1], seed=3)
    previous = 0
    for start in (*segments, len(samples)):
        learner.partial_fit(samples[previous:start])
        if start < len(samples):
            learner.new_segment()
        previous = start
    return learner


# -- the objective's known answers ---------------------------------------------------------
def test_on_a_line_the_slowest_coordinate_orders_the_states() -> None:
    n = 12
    learner = fitted(line_walk(n, 6000, seed=0), dims=1, basis=200, ridge=0.0)
    code = learner.encode(np.eye(n))[:, 0]
    # the Fiedler vector of a path is monotone along it (cos(pi k / n)): either direction
    steps = np.diff(code)
    assert np.all(steps > 0) or np.all(steps < 0), code


def test_on_a_ring_distance_in_the_encoding_grows_with_the_steps_apart() -> None:
    n = 12
    learner = fitted(line_walk(n, 8000, seed=1, ring=True), dims=2, basis=200, ridge=0.0)
    codes = learner.encode(np.eye(n))
    for origin in range(n):
        distance = np.linalg.norm(codes - codes[origin], axis=1)
        by_steps = [distance[(origin + k) % n] for k in range(n // 2 + 1)]
        assert np.all(np.diff(by_steps) > 0), (origin, np.round(by_steps, 3))


def test_no_edge_spans_a_restart() -> None:
    # two lines of states, visited in alternating segments with a teleport between: told
    # about the restarts, the walk's graph has two components and the slowest coordinate
    # is the component (slowness 0); not told, the teleports join them
    a, b = line_walk(8, 8000, seed=2), line_walk(8, 8000, seed=3)
    samples = np.zeros((8000, 16))
    starts = tuple(range(200, 8000, 200))
    component = np.zeros(8000, dtype=bool)
    for k, start in enumerate((0, *starts)):
        rows = slice(start, start + 200)
        if k % 2:
            samples[rows, 8:] = b[rows]
            component[rows] = True
        else:
            samples[rows, :8] = a[rows]
    told = fitted(samples, starts, dims=1, basis=200, ridge=0.0)
    untold = fitted(samples, (), dims=1, basis=200, ridge=0.0)
    assert told.encoder is not None and untold.encoder is not None
    assert told.encoder.slowness[0] < 1e-9 < untold.encoder.slowness[0]
    code = told.encode(samples)[:, 0]
    assert code[component].min() > code[~component].max() or (
        code[component].max() < code[~component].min()
    )


def test_same_segment_pairs() -> None:
    assert same_segment_pairs(6, np.array([3]), 1).tolist() == [0, 1, 3, 4]
    assert same_segment_pairs(6, np.array([3]), 2).tolist() == [0, 3]
    assert same_segment_pairs(6, np.array([], dtype=np.int64), 5).tolist() == [0]
    assert same_segment_pairs(3, np.array([], dtype=np.int64), 3).tolist() == []


def test_the_random_walk_tells_the_learner_of_each_restart() -> None:
    class Recorder(sopta.testing.FakeFeatureLearner):  # type: ignore[name-defined,misc]
        def __init__(self, prototypes: np.ndarray) -> None:
            super().__init__(prototypes)
            self.seen = 0
            self.segments: list[int] = []

        def partial_fit(self, samples: np.ndarray) -> None:
            super().partial_fit(samples)
            self.seen += len(samples)

        def new_segment(self) -> None:
            self.segments.append(self.seen)

    world = FakeWorld(length=30)
    learner = Recorder(np.zeros((2, world.observation_size)))
    explorer = RandomWalkExplorer(
        RandomWalkConfig(steps=95, restart_every=20, batch_size=7, min_coverage=0.0)
    )
    report = explorer.explore(world, learner, np.random.default_rng(0))
    # samples: the start, then per 20 steps a restart sample before the next 20 moves
    assert report.restarts == 4
    assert learner.segments == [21, 42, 63, 84]


# -- the kit, save and load ----------------------------------------------------------------
@pytest.mark.parametrize(
    "quantizer",
    [{"type": "gng", "max_nodes": 10}, {"type": "som", "rows": 3, "cols": 3, "init_samples": 20}],
)
def test_conforms(quantizer: dict[str, object]) -> None:
    results = check_feature_learner("laplacian", {**SMALL, "quantizer": quantizer})
    # every check passes but the compiled form's, which it does not have (the Python loop)
    skipped = {r.check for r in results if r.status == "skipped"}
    assert skipped == {"check_feature_learner_compiled_form_agrees"}
    assert all(r.status == "passed" for r in results if r.check not in skipped)


def test_save_and_load_continue_exactly_without_pickle(tmp_path: Path) -> None:
    samples = line_walk(10, 600, seed=4)
    config = LaplacianConfig.model_validate({**SMALL, "encoder_samples": 300})
    whole = LaplacianFeatures(config, 10, seed=5)
    whole.partial_fit(samples)
    for cut in (150, 450):  # before and after the encoding is solved
        first = LaplacianFeatures(config, 10, seed=5)
        first.partial_fit(samples[:cut])
        path = tmp_path / f"features-{cut}.npz"
        first.save(path)
        with zipfile.ZipFile(path) as archive:
            assert all(name.endswith(".npy") for name in archive.namelist())
        with np.load(path, allow_pickle=False) as data:  # readable without pickle
            assert all(data[key].dtype != object for key in data.files)
        loaded = LaplacianFeatures.load(path)
        if cut > 300:
            assert np.array_equal(loaded.encode(samples), first.encode(samples))
            assert np.array_equal(loaded.winners(samples), first.winners(samples))
        loaded.partial_fit(samples[cut:])
        assert np.array_equal(loaded.encode(samples), whole.encode(samples))
        assert np.array_equal(loaded.unit_codes, whole.unit_codes)
        assert np.array_equal(loaded.prototypes, whole.prototypes)


def test_a_file_with_another_basis_is_refused(tmp_path: Path) -> None:
    learner = LaplacianFeatures(LaplacianConfig.model_validate(SMALL), 10, seed=5)
    learner.partial_fit(line_walk(10, 200, seed=6))
    path = tmp_path / "features.npz"
    learner.save(path)
    arrays, meta = sopta.load_state(path, kind="feature_learner", name="laplacian")
    arrays["omega"] = arrays["omega"] + 1.0
    sopta.save_state(path, kind="feature_learner", name="laplacian", arrays=arrays, meta=meta)
    with pytest.raises(sopta.SoptaError, match="not the one of its seed"):
        LaplacianFeatures.load(path)


def test_queries_before_the_encoding_say_why() -> None:
    learner = LaplacianFeatures(LaplacianConfig.model_validate(SMALL), 10, seed=5)
    learner.partial_fit(line_walk(10, 50, seed=6))
    with pytest.raises(sopta.SoptaError, match="first 100 samples and 50 have come"):
        learner.winner(np.eye(10)[0])


@pytest.mark.parametrize(
    ("quantizer", "message"),
    [
        ({"type": "nope"}, "nope"),
        ({"type": "laplacian"}, "cannot be laplacian itself"),
        ({"type": "gng", "max_nodes": -1}, "max_nodes"),
        ({}, "needs a 'type'"),
    ],
)
def test_a_bad_quantizer_is_refused(quantizer: dict[str, object], message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        LaplacianConfig.model_validate({"quantizer": quantizer})


# -- the real laser world, a tiny budget -----------------------------------------------------
@pytest.mark.filterwarnings("ignore:random_walk. exploration covered")
def test_the_ablation_runs_in_the_laser_world(tmp_path: Path) -> None:
    from sopta._cli.inspect import inspect_store
    from sopta._config.models import load_experiment
    from sopta._experiment.driver import run_experiment
    from sopta._experiment.store import ResultsStore

    config = Path(__file__).resolve().parents[1] / "configs/ablations/laplacian_features.yaml"
    overrides = [
        "runs=1",
        "episodes=3",
        "runner.workers=1",
        "agent.explorer.steps=1500",
        "agent.explorer.restart_every=300",
        "agent.feature_learner.encoder_samples=1200",
        "agent.world.max_steps=400",
    ]
    experiment = load_experiment(config, overrides)
    out = tmp_path / "out"
    summary = run_experiment(experiment, out, quiet=True)
    assert set(summary["conditions"]) == {"primitive", "options", "options_laplacian"}
    reports = [json.loads(p.read_text()) for p in out.glob("features/*/set-0.json")]
    assert sorted(r["units"] for r in reports)[0] >= 2
    report = inspect_store(ResultsStore(out), sopta.get_registry())
    pooled = report["conditions"]["options_laplacian"]["pooled"]
    assert pooled["runs"] == 1 and pooled["top_outcome_share"] is not None


def test_the_kit_checks_the_queries_in_the_learners_own_space() -> None:
    # a learner that says it measures in an encoding (twice the scan) but answers in the scan
    class SaysEncodedAnswersRaw(sopta.testing.FakeFeatureLearner):  # type: ignore[name-defined,misc]
        def encode(self, samples: np.ndarray) -> np.ndarray:
            return 2.0 * np.asarray(samples, dtype=float)

        @property
        def unit_codes(self) -> np.ndarray:
            return 2.0 * self.prototypes

    def make(ctx: sopta.BuildContext) -> sopta.FeatureLearner:
        rng = np.random.default_rng(ctx.seed)
        return SaysEncodedAnswersRaw(rng.uniform(1.0, 8.0, (5, ctx.observation_size)))

    results = {r.check: r.status for r in check_feature_learner(make, on_fail="return")}
    assert results["check_feature_learner_queries_agree_with_numpy"] == "failed"
