"""The ``som`` feature learner: lattice, schedule, initialisation, backends, persistence."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

import sopta
from sopta.testing import FakeFeatureLearner
from sopta_plugins.som import SelfOrganizingMap, SOMConfig
from sopta_plugins.som._learner import lattice_positions, pca_grid


def som(dim: int, seed: int = 0, **values: object) -> SelfOrganizingMap:
    return SelfOrganizingMap(SOMConfig(**values), dim, seed=seed)  # type: ignore[arg-type]


def square(n: int, seed: int = 0) -> np.ndarray:
    """Uniform samples of the unit square, embedded in 3-d (third coordinate 0.1 * noise)."""
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.random((n, 2)), 0.1 * rng.random(n)])


def same_map(a: SelfOrganizingMap, b: SelfOrganizingMap) -> bool:
    return (
        a.initialised == b.initialised
        and a.steps == b.steps
        and np.array_equal(a._wt, b._wt)
        and np.array_equal(a._pending, b._pending)
    )


# -- lattice, schedule, initialisation -------------------------------------------------------
def test_lattice_positions() -> None:
    rect = lattice_positions(3, 4, "rectangular")
    assert rect.shape == (12, 2) and rect[4 * 2 + 3].tolist() == [3.0, 2.0]  # row 2, col 3
    hexa = lattice_positions(5, 5, "hexagonal")
    centre = 2 * 5 + 2
    distances = np.linalg.norm(hexa - hexa[centre], axis=1)
    assert np.sum(np.isclose(distances, 1.0)) == 6  # six neighbours at distance 1
    assert np.sum(distances < 1.0 - 1e-9) == 1  # only the unit itself is closer


@pytest.mark.parametrize("decay", ["linear", "exponential"])
def test_the_schedule_goes_from_start_to_end_and_stays(decay: str) -> None:
    m = som(
        3,
        decay=decay,
        total_steps=1000,
        learning_rate_start=0.5,
        learning_rate_end=0.02,
        sigma_start=4.0,
        sigma_end=0.5,
        init="samples",
        init_samples=10,
    )
    assert (m.learning_rate, m.sigma) == (0.5, 4.0)
    data = square(1500)
    m.partial_fit(data[:500])
    if decay == "linear":
        assert m.learning_rate == pytest.approx(0.5 + (0.02 - 0.5) * 0.5)
        assert m.sigma == pytest.approx(4.0 + (0.5 - 4.0) * 0.5)
    else:
        assert m.learning_rate == pytest.approx(0.5 * (0.02 / 0.5) ** 0.5)
        assert m.sigma == pytest.approx(4.0 * (0.5 / 4.0) ** 0.5)
    m.partial_fit(data[500:])
    assert m.steps == 1500
    assert m.learning_rate == pytest.approx(0.02) and m.sigma == pytest.approx(0.5)


def test_sigma_defaults_to_half_the_longer_side() -> None:
    assert SOMConfig(rows=6, cols=10).initial_sigma == 5.0
    assert SOMConfig(rows=6, cols=10, sigma_start=2.0).initial_sigma == 2.0


def test_pca_initialisation_spans_the_principal_plane() -> None:
    rng = np.random.default_rng(0)
    # a flat cloud: spread 3 along e0, 1 along e1, none along e2, centred at (5, 5, 5)
    data = np.column_stack([3 * rng.normal(size=2000), rng.normal(size=2000), np.zeros(2000)])
    data += 5.0
    grid = pca_grid(data, 5, 3)
    np.testing.assert_allclose(grid[:, 2], 5.0, atol=1e-9)  # in the plane of the data
    np.testing.assert_allclose(grid.mean(axis=0), data.mean(axis=0), atol=1e-9)
    # neighbouring units are a constant step apart: +-1 standard deviation along each
    # component over the lattice, the row direction along the first component
    row_step = grid[3] - grid[0]  # unit (1, 0) - unit (0, 0)
    col_step = grid[1] - grid[0]
    assert np.linalg.norm(row_step) * (5 - 1) / 2 == pytest.approx(data[:, 0].std(), rel=1e-2)
    assert np.linalg.norm(col_step) * (3 - 1) / 2 == pytest.approx(data[:, 1].std(), rel=1e-2)
    assert abs(row_step @ col_step) < 1e-9
    np.testing.assert_allclose(grid[3 * 4 + 2] - grid[3 * 3 + 1], row_step + col_step, atol=1e-9)


def test_the_first_init_samples_are_buffered_then_trained_in_order() -> None:
    data = square(800)
    m = som(3, init_samples=300, total_steps=800)
    m.partial_fit(data[:200])
    assert not m.initialised and m.n_units == 0 and m.steps == 0
    with pytest.raises(sopta.SoptaError, match="200 of the 300 samples"):
        m.winner(data[0])
    m.partial_fit(data[200:400])
    assert m.initialised and m.n_units == 100 and m.steps == 400
    whole = som(3, init_samples=300, total_steps=800)
    whole.partial_fit(data[:400])
    assert same_map(m, whole)
    pieces = som(3, init_samples=300, total_steps=800)
    for start in range(0, 400, 9):
        pieces.partial_fit(data[start : min(start + 9, 400)])
    assert same_map(pieces, whole)


def test_explicit_initialisation() -> None:
    data = square(500)
    m = som(3, init="pca", rows=4, cols=4, init_samples=1000)
    m.partial_fit(data[:100])
    m.initialize(data)
    np.testing.assert_allclose(m.prototypes, pca_grid(data, 4, 4), atol=0.6)  # then trained
    assert m.steps == 100  # the buffered samples were trained on after initialisation
    with pytest.raises(sopta.SoptaError, match="already initialised"):
        m.initialize(data)


def test_sample_initialisation_picks_samples_with_the_seed() -> None:
    data = square(100)
    a = som(3, seed=1, init="samples", init_samples=100, rows=3, cols=3)
    a.initialize(data)
    rows = {tuple(r) for r in data}
    assert all(tuple(p) in rows for p in a.prototypes)  # prototypes are samples
    b = som(3, seed=1, init="samples", init_samples=100, rows=3, cols=3)
    b.initialize(data)
    c = som(3, seed=2, init="samples", init_samples=100, rows=3, cols=3)
    c.initialize(data)
    assert np.array_equal(a.prototypes, b.prototypes)
    assert not np.array_equal(a.prototypes, c.prototypes)


# -- learning --------------------------------------------------------------------------------
def test_learns_known_clusters() -> None:
    """Four clusters (noise 0.05 in 5-d, a sample ~0.11 from its centre) on a 2x2 map: each
    centre gets its own unit within 0.05 and the quantization error is below 0.15."""
    rng = np.random.default_rng(0)
    centres = rng.uniform(-3.0, 3.0, (4, 5))
    data = centres[rng.integers(0, 4, 4000)] + rng.normal(0, 0.05, (4000, 5))
    m = som(
        5,
        rows=2,
        cols=2,
        sigma_start=1.0,
        sigma_end=0.05,
        total_steps=3000,
        learning_rate_end=0.005,
        init="samples",
        init_samples=200,
    )
    m.partial_fit(data)
    distances = np.linalg.norm(centres[:, None, :] - m.prototypes[None], axis=2)
    assert sorted(distances.argmin(axis=1).tolist()) == [0, 1, 2, 3]
    assert np.all(distances.min(axis=1) < 0.05)
    assert m.quantization_error(data[:1000]) < 0.15


@pytest.mark.parametrize("topology", ["rectangular", "hexagonal"])
def test_topographic_error_falls_during_training(topology: str) -> None:
    data = square(6000)
    m = som(
        3,
        rows=8,
        cols=8,
        topology=topology,
        init="samples",
        init_samples=64,
        total_steps=5000,
        sigma_end=0.8,
    )
    m.initialize(data[:64])  # random samples as prototypes: the lattice is scrambled
    probe = square(1000, seed=1)
    errors = [m.topographic_error(probe)]
    for chunk in np.array_split(data, 5):
        m.partial_fit(chunk)
        errors.append(m.topographic_error(probe))
    assert errors[0] > 0.5
    assert errors[-1] < 0.1 and errors[-1] < errors[0] / 5
    quantization = m.quantization_error(probe)
    assert quantization < 0.1  # an 8x8 grid over the unit square: cells ~0.125 wide


def test_matches_minisom_given_the_same_start_and_schedule() -> None:
    minisom = pytest.importorskip("minisom")
    data = square(2000, seed=3) * 4.0
    m = som(
        3,
        rows=5,
        cols=6,
        sigma_start=3.0,
        sigma_end=1.0,
        decay="linear",
        learning_rate_start=0.5,
        learning_rate_end=0.01,
        total_steps=2000,
        init="pca",
        init_samples=100,
    )
    m.initialize(data[:100])
    start = np.array(m.prototypes)
    m.partial_fit(data)

    def lr_decay(lr0: float, t: int, total: int) -> float:
        return lr0 + (0.01 - lr0) * (min(t, total) / total)

    ref = minisom.MiniSom(
        5,
        6,
        3,
        sigma=3.0,
        learning_rate=0.5,
        decay_function=lr_decay,
        sigma_decay_function="linear_decay_to_one",
        random_seed=0,
    )
    ref._weights = start.reshape(5, 6, 3).copy()
    ref.train(data, len(data))
    np.testing.assert_allclose(m.prototypes, ref.get_weights().reshape(30, 3), atol=1e-9)
    assert m.topographic_error(data) == pytest.approx(ref.topographic_error(data))


# -- backends, determinism -------------------------------------------------------------------
@pytest.mark.parametrize(
    "values", [{"init": "pca"}, {"init": "samples", "topology": "hexagonal", "decay": "linear"}]
)
def test_numba_and_numpy_backends_agree(values: dict[str, object]) -> None:
    data = np.random.default_rng(2).normal(size=(1500, 9))
    common = {"rows": 6, "cols": 5, "total_steps": 1500, "init_samples": 100, **values}
    fast, reference = som(9, **common), som(9, backend="numpy", **common)
    fast.partial_fit(data)
    reference.partial_fit(data)
    np.testing.assert_allclose(fast.prototypes, reference.prototypes, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(fast.winners(data), reference.winners(data))
    assert fast.topographic_error(data) == reference.topographic_error(data)
    assert fast.quantization_error(data) == pytest.approx(reference.quantization_error(data))
    for x in data[:20]:
        assert fast.winner(x) == reference.winner(x)
        assert fast.two_winners(x) == reference.two_winners(x)
        np.testing.assert_allclose(fast.activations(x), reference.activations(x), atol=1e-12)


def test_same_seed_same_map() -> None:
    data = square(1000)
    a = som(3, seed=7, init="samples", init_samples=50)
    b = som(3, seed=7, init="samples", init_samples=50)
    a.partial_fit(data)
    b.partial_fit(data)
    assert same_map(a, b)


def test_queries_agree_with_plain_numpy() -> None:
    data = square(1500)
    m = som(3, rows=4, cols=5, total_steps=1500, init_samples=100)
    m.partial_fit(data)
    q = square(200, seed=5)
    d2 = ((q[:, None, :] - m.prototypes[None]) ** 2).sum(axis=2)
    np.testing.assert_array_equal(m.winners(q), d2.argmin(axis=1))
    assert [m.winner(x) for x in q] == d2.argmin(axis=1).tolist()
    order = np.argsort(d2, axis=1, kind="stable")
    assert [m.two_winners(x) for x in q[:30]] == [tuple(r[:2]) for r in order[:30]]
    assert m.second_winner(q[0]) == order[0, 1]
    generic = FakeFeatureLearner(np.array(m.prototypes))
    assert m.quantization_error(q) == pytest.approx(generic.quantization_error(q))
    np.testing.assert_allclose(m.activations(q[0]), generic.activations(q[0]), rtol=1e-12)
    assert m.activation(q[0], 4) == m.activations(q[0])[4]
    for unit in (0, 7, 19):
        w = np.array(m.prototypes[unit])
        assert m.activations(w)[unit] == 0.0 and np.argmax(m.activations(w)) == unit
    # topographic error by hand: best two units more than one diagonal step apart
    lattice = m.lattice
    far = np.linalg.norm(lattice[order[:, 0]] - lattice[order[:, 1]], axis=1) > np.sqrt(2) + 1e-9
    assert m.topographic_error(q) == pytest.approx(far.mean())


# -- bad input -------------------------------------------------------------------------------
def test_bad_input_is_refused_clearly() -> None:
    m = som(3, init_samples=10)
    with pytest.raises(sopta.SoptaError, match="not initialised"):
        m.activations(np.zeros(3))
    with pytest.raises(sopta.SoptaError, match=r"x\[None, :\]"):
        m.partial_fit(np.zeros(3))
    with pytest.raises(sopta.SoptaError, match="sample 0 contains NaN"):
        m.partial_fit(np.full((2, 3), np.nan))
    m.partial_fit(square(10))
    with pytest.raises(sopta.SoptaError, match=r"shape \(3,\)"):
        m.winner(np.zeros(2))
    with pytest.raises(sopta.SoptaError, match="NaN"):
        m.winner(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(sopta.SoptaError, match="out of range"):
        m.activation(np.zeros(3), 100)
    with pytest.raises(sopta.SoptaError, match="dimension"):
        som(0)


@pytest.mark.parametrize(
    "values",
    [
        {"rows": 1, "cols": 1},
        {"learning_rate_end": 0.9},
        {"sigma_start": 1.0, "sigma_end": 2.0},
        {"init": "pca", "init_samples": 1},
        {"sigma_end": 0.0},
        {"topology": "torus"},
        {"total_steps": 0},
        {"decay": "cosine"},
        {"radius": 3},
    ],
)
def test_bad_config_values_are_refused(values: dict[str, object]) -> None:
    with pytest.raises(ValidationError):
        SOMConfig(**values)  # type: ignore[arg-type]


# -- persistence -----------------------------------------------------------------------------
@pytest.mark.parametrize("cut", [30, 99, 100, 101, 700])
def test_continuing_from_a_saved_map_equals_never_stopping(tmp_path: Path, cut: int) -> None:
    """Cut before, at and after initialisation: the buffered samples, the schedule's step
    and the random generator (used by init='samples') are all in the file."""
    data = square(1200)
    values = {"init": "samples", "init_samples": 100, "total_steps": 1000, "rows": 5, "cols": 5}
    straight = som(3, seed=4, **values)
    straight.partial_fit(data)
    first = som(3, seed=4, **values)
    first.partial_fit(data[:cut])
    first.save(tmp_path / "som.npz")
    resumed = SelfOrganizingMap.load(tmp_path / "som.npz")
    assert same_map(first, resumed) and resumed.config == first.config
    resumed.partial_fit(data[cut:])
    assert same_map(straight, resumed)


def test_corrupted_and_foreign_files_are_refused(tmp_path: Path) -> None:
    m = som(3, init_samples=10)
    m.partial_fit(square(50))
    good = tmp_path / "som.npz"
    m.save(good)
    torn = tmp_path / "torn.npz"
    torn.write_bytes(good.read_bytes()[:300])
    with pytest.raises(sopta.SoptaError, match="corrupted"):
        SelfOrganizingMap.load(torn)
    FakeFeatureLearner(np.eye(3)).save(tmp_path / "fake.npz")
    with pytest.raises(sopta.SoptaError, match="expected 'som'"):
        SelfOrganizingMap.load(tmp_path / "fake.npz")
    meta = {
        "state_version": 1,
        "config": m.config.model_dump(mode="json"),
        "dim": 3,
        "initialised": True,
        "steps": 50,
        "rng_state": "{}",
    }
    arrays = {"prototypes": np.array(m.prototypes), "pending": np.zeros((0, 3))}
    cases = {
        "bad random-generator state": ({}, {}),
        "inconsistent": ({"pending": np.zeros((5, 3))}, {"rng_state": meta["rng_state"]}),
        "layout version": ({}, {"state_version": 2}),
        "invalid config": ({}, {"config": {"type": "som", "rows": 0}}),
        "non-float64": ({"prototypes": np.zeros((100, 3), dtype=np.float32)}, {}),
    }
    for message, (array_changes, meta_changes) in cases.items():
        path = tmp_path / "bad.npz"
        sopta.save_state(
            path,
            kind="feature_learner",
            name="som",
            arrays={**arrays, **array_changes},
            meta={**meta, **meta_changes},
        )
        with pytest.raises(sopta.SoptaError, match=message):
            SelfOrganizingMap.load(path)


def test_registered_with_a_loader(tmp_path: Path) -> None:
    registry = sopta.get_registry()
    component = registry.get("feature_learner", "som")
    assert component.spec.config_model is SOMConfig and component.spec.load is not None
    ctx = sopta.BuildContext(observation_size=3, seed=5)
    m = registry.build("feature_learner", SOMConfig(rows=3, cols=4, init_samples=20), ctx)
    assert isinstance(m, SelfOrganizingMap) and m.max_units == 12 and m.dim == 3
    m.partial_fit(square(100))
    m.save(tmp_path / "m.npz")
    assert same_map(component.spec.load(tmp_path / "m.npz"), m)


# -- real T-maze scans -----------------------------------------------------------------------
class ScanRecorder(FakeFeatureLearner):
    def __init__(self, dim: int) -> None:
        super().__init__(np.zeros((1, dim)))
        self.batches: list[np.ndarray] = []

    def partial_fit(self, samples: np.ndarray) -> None:
        self.batches.append(np.array(samples))


def explore_tmaze(learner: sopta.FeatureLearner, seed: int, steps: int) -> None:
    registry = sopta.get_registry()
    if "laser_maze" not in registry.components("world"):
        pytest.skip("the laser_maze world plugin is not available yet")
    world = registry.build(
        "world", registry.get("world", "laser_maze").spec.config_model(map="tmaze")
    )
    explorer = registry.build(
        "explorer",
        registry.get("explorer", "random_walk").spec.config_model(
            steps=steps, restart_every=500, min_coverage=0.0
        ),
    )
    explorer.explore(world, learner, np.random.default_rng(seed))


def test_learns_the_tmaze() -> None:
    """A 10x10 SOM annealed over a 50,000-step walk with restarts: held-out scans are ~8.5 m
    from their winner (measured 8.3-8.8 over seeds 0-3; ~30 m between two random scans) and
    the topographic error is below 0.15 (measured 0.06-0.11)."""
    held_out = ScanRecorder(180)
    explore_tmaze(held_out, seed=100, steps=5000)
    test = np.concatenate(held_out.batches)
    m = som(180, total_steps=50_100)
    explore_tmaze(m, seed=0, steps=50_000)
    assert m.steps == 50_100  # one scan per step, at the first pose and at each of 99 restarts
    assert m.quantization_error(test) < 9.5
    assert m.topographic_error(test) < 0.15
