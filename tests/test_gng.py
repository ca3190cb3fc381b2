"""The ``gng`` feature learner: Fritzke's rules, graph validity, backends, persistence."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

import sopta
from sopta.testing import FakeFeatureLearner
from sopta_plugins.gng import GNGConfig, GrowingNeuralGas


def clusters(
    n: int, centres: np.ndarray, noise: float, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, len(centres), n)
    return centres[labels] + rng.normal(0.0, noise, (n, centres.shape[1])), labels


def well_separated_centres(k: int = 5, dim: int = 10, seed: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-5.0, 5.0, (k, dim))


def gng(dim: int, **values: object) -> GrowingNeuralGas:
    return GrowingNeuralGas(GNGConfig(**values), dim)  # type: ignore[arg-type]


def same_network(a: GrowingNeuralGas, b: GrowingNeuralGas) -> bool:
    return (
        a.n_units == b.n_units
        and np.array_equal(a.prototypes, b.prototypes)
        and np.array_equal(a.errors, b.errors)
        and np.array_equal(a.edges, b.edges)
        and np.array_equal(a.edge_ages, b.edge_ages)
        and a.adaptation_steps == b.adaptation_steps
    )


# -- Fritzke's algorithm ---------------------------------------------------------------------
def test_the_defaults_are_fritzkes() -> None:
    c = GNGConfig()
    assert (c.eps_b, c.eps_n, c.max_edge_age, c.insertion_interval, c.alpha, c.d) == (
        0.2,
        0.006,
        50,
        100,
        0.5,
        0.995,
    )


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_one_step_follows_fritzkes_rules_exactly(backend: str) -> None:
    """Two units from the first two samples; one adaptation step with insertion interval 1:
    adapt winner and neighbour, error += squared distance, insert between q and f."""
    c = GNGConfig(eps_b=0.2, eps_n=0.05, insertion_interval=1, alpha=0.5, d=0.9, backend=backend)  # type: ignore[arg-type]
    net = GrowingNeuralGas(c, 2)
    a, b, x = np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([0.1, 0.3])
    net.partial_fit(np.stack([a, b]))
    assert net.n_units == 2 and net.edges.tolist() == [[0, 1]]
    net.partial_fit(x[None, :])
    w0 = a + 0.2 * (x - a)
    w1 = b + 0.05 * (x - b)
    error0 = float(np.sum((x - a) ** 2))
    assert net.n_units == 3
    np.testing.assert_array_equal(net.prototypes[0], w0)
    np.testing.assert_array_equal(net.prototypes[1], w1)
    np.testing.assert_array_equal(net.prototypes[2], 0.5 * (w0 + w1))
    # q = 0 (error), f = 1 (its only neighbour): errors alpha-scaled, r inherits q's, all * d
    np.testing.assert_allclose(net.errors, [error0 * 0.5 * 0.9, 0.0, error0 * 0.5 * 0.9])
    assert net.edges.tolist() == [[0, 2], [1, 2]]  # q-f replaced by q-r and r-f
    assert net.edge_ages.tolist() == [0, 0]


def white_box(
    positions: list[float], edges: list[tuple[int, int]], **values: object
) -> GrowingNeuralGas:
    """A 1-d network with units at ``positions`` and the given edges (age 0), built through the
    private arrays so that the scenario is exact; learning rates ~0 so nothing really moves."""
    net = gng(1, eps_b=1e-12, eps_n=0.0, insertion_interval=10_000, max_nodes=6, **values)
    n = len(positions)
    net._wt[0, :n] = positions
    for i, k in edges:
        net._age[i, k] = net._age[k, i] = 0
    net._counters[0] = net._n = n
    net._samples_seen = 2
    assert net.graph_problem() is None
    return net


def test_old_edges_go_and_units_left_without_edges_are_removed() -> None:
    net = white_box([0.0, 1.0, 5.0], [(0, 1), (1, 2)], max_edge_age=2)
    net.partial_fit(np.full((3, 1), 0.2))  # winner 0, second 1: only unit 0's edges age
    assert net.n_units == 3 and net.edge_ages.tolist() == [0, 0]
    net.partial_fit(np.full((2, 1), 0.9))  # winner 1, second 0: edge 1-2 ages to 1, 2
    assert net.n_units == 3 and net.edge_ages.tolist() == [0, 2]
    net.partial_fit(np.full((1, 1), 0.9))  # age 3 > max_edge_age: edge goes, unit 2 with it
    assert net.n_units == 2
    np.testing.assert_allclose(net.prototypes[:, 0], [0.0, 1.0], atol=1e-9)
    assert net.edges.tolist() == [[0, 1]] and net.graph_problem() is None


def test_a_unit_that_keeps_another_edge_survives() -> None:
    net = white_box([0.0, 1.0, 5.0, 7.0], [(0, 1), (1, 2), (2, 3)], max_edge_age=1)
    net.partial_fit(np.full((2, 1), 0.9))  # edge 1-2 goes; unit 2 still has 2-3
    assert net.n_units == 4 and net.edges.tolist() == [[0, 1], [2, 3]]


def test_removal_moves_the_last_unit_into_the_freed_index() -> None:
    net = white_box([0.0, 1.0, 5.0, 7.0], [(0, 1), (1, 2), (0, 3)], max_edge_age=1)
    net.partial_fit(np.full((2, 1), 0.9))  # edge 1-2 goes, unit 2 is isolated and removed
    assert net.n_units == 3
    np.testing.assert_allclose(net.prototypes[:, 0], [0.0, 1.0, 7.0], atol=1e-9)  # 3 is now 2
    assert net.edges.tolist() == [[0, 1], [0, 2]] and net.graph_problem() is None


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_never_exceeds_max_nodes_and_keeps_a_valid_graph(seed: int) -> None:
    rng = np.random.default_rng(seed)
    data = rng.normal(size=(6000, 4)) * rng.uniform(0.5, 2.0, 4)
    net = gng(4, max_nodes=25, insertion_interval=20, max_edge_age=3)
    sizes = []
    for chunk in np.array_split(data, 60):
        net.partial_fit(chunk)
        sizes.append(net.n_units)
        assert net.n_units <= 25
        assert net.graph_problem() is None
    assert max(sizes) == 25
    # a small max_edge_age makes units die and be replaced: the removal path really ran
    assert any(b < a for a, b in itertools.pairwise(sizes))


def test_grows_one_unit_per_insertion_interval_until_max_nodes() -> None:
    centres = well_separated_centres()
    data, _ = clusters(3000, centres, 0.05)
    net = gng(10, max_nodes=12, insertion_interval=100, max_edge_age=1000)
    for k in range(1, 30):
        net.partial_fit(data[(k - 1) * 100 : k * 100])
        # 2 initial units; +1 every 100 adaptation steps (the first two samples are no steps)
        expected = min(12, 2 + max(0, k * 100 - 2) // 100)
        assert net.n_units == expected


def test_learns_known_clusters() -> None:
    """Five clusters (noise 0.05 in 10-d, so a sample is ~0.16 from its centre): every centre
    gets a prototype closer than a typical sample (0.16) and the quantization error is below
    0.25."""
    centres = well_separated_centres()
    data, _ = clusters(5000, centres, 0.05)
    net = gng(10, max_nodes=10, eps_b=0.05, eps_n=0.0006, insertion_interval=200)
    net.partial_fit(data)
    nearest = np.min(np.linalg.norm(centres[:, None, :] - net.prototypes[None], axis=2), axis=1)
    assert np.all(nearest < 0.16), nearest
    test, _ = clusters(1000, centres, 0.05, seed=9)
    assert net.quantization_error(test) < 0.25


# -- backends, batching, determinism ---------------------------------------------------------
@pytest.mark.parametrize("max_edge_age", [3, 50])
def test_numba_and_numpy_backends_are_identical(max_edge_age: int) -> None:
    rng = np.random.default_rng(3)
    data = rng.normal(size=(2500, 7))
    values = {"max_nodes": 30, "insertion_interval": 25, "max_edge_age": max_edge_age}
    fast, reference = gng(7, **values), gng(7, backend="numpy", **values)
    for chunk in np.array_split(data, 5):
        fast.partial_fit(chunk)
        reference.partial_fit(chunk)
        assert same_network(fast, reference)
    queries = rng.normal(size=(200, 7))
    np.testing.assert_array_equal(fast.winners(queries), reference.winners(queries))
    assert fast.quantization_error(queries) == reference.quantization_error(queries)
    for x in queries[:20]:
        assert fast.winner(x) == reference.winner(x)
        assert fast.two_winners(x) == reference.two_winners(x)
        np.testing.assert_array_equal(fast.activations(x), reference.activations(x))


def test_batch_boundaries_do_not_change_the_network() -> None:
    data = np.random.default_rng(4).normal(size=(1500, 5))
    whole, pieces = (
        gng(5, max_nodes=20, insertion_interval=30),
        gng(5, max_nodes=20, insertion_interval=30),
    )
    whole.partial_fit(data)
    for start in range(0, 1500, 7):
        pieces.partial_fit(data[start : start + 7])
    assert same_network(whole, pieces)


def test_same_data_gives_the_same_network() -> None:
    data = np.random.default_rng(5).normal(size=(1000, 6))
    a, b = gng(6, max_nodes=15), gng(6, max_nodes=15)
    a.partial_fit(data)
    b.partial_fit(data)
    assert same_network(a, b)


# -- queries ---------------------------------------------------------------------------------
def trained(dim: int = 6, n: int = 2000, seed: int = 6) -> tuple[GrowingNeuralGas, np.ndarray]:
    data = np.random.default_rng(seed).normal(size=(n, dim))
    net = gng(dim, max_nodes=20, insertion_interval=50)
    net.partial_fit(data)
    return net, data


def test_queries_agree_with_plain_numpy() -> None:
    net, data = trained()
    queries = data[:300]
    d2 = ((queries[:, None, :] - net.prototypes[None]) ** 2).sum(axis=2)
    np.testing.assert_array_equal(net.winners(queries), d2.argmin(axis=1))
    assert [net.winner(x) for x in queries] == net.winners(queries).tolist()
    order = np.argsort(d2, axis=1, kind="stable")
    assert [net.two_winners(x) for x in queries[:50]] == [tuple(r[:2]) for r in order[:50]]
    assert net.second_winner(queries[0]) == order[0, 1]
    assert net.quantization_error(queries) == pytest.approx(np.sqrt(d2.min(axis=1)).mean())
    # the interface's generic implementations give the same numbers
    generic = FakeFeatureLearner(np.array(net.prototypes))
    assert net.quantization_error(queries) == pytest.approx(generic.quantization_error(queries))
    x = queries[1]
    np.testing.assert_allclose(net.activations(x), generic.activations(x), rtol=1e-12)
    assert net.activation(x, 3) == net.activations(x)[3]


def test_activation_peaks_at_the_prototype() -> None:
    net, _ = trained()
    for unit in range(net.n_units):
        w = np.array(net.prototypes[unit])
        acts = net.activations(w)
        assert acts[unit] == 0.0 and np.argmax(acts) == unit
        assert net.activation(w + 0.01, unit) < 0.0


def test_prototypes_are_a_read_only_snapshot() -> None:
    net, data = trained()
    snapshot = net.prototypes
    with pytest.raises(ValueError):
        snapshot[0, 0] = 1.0
    before = snapshot.copy()
    net.partial_fit(data[:100])
    np.testing.assert_array_equal(snapshot, before)
    assert not np.array_equal(net.prototypes, before)


def test_winner_accepts_lists_and_other_dtypes() -> None:
    net, data = trained()
    x = data[7]
    assert (
        net.winner(list(x)) == net.winner(x) == net.winner(x.astype(np.float32).astype(np.float64))
    )
    assert net.winner(np.asfortranarray(np.stack([x, x]))[0]) == net.winner(x)


# -- bad input -------------------------------------------------------------------------------
def test_bad_input_is_refused_clearly() -> None:
    net = gng(3)
    with pytest.raises(sopta.SoptaError, match="no units yet"):
        net.winner(np.zeros(3))
    with pytest.raises(sopta.SoptaError, match="no units yet"):
        net.activations(np.zeros(3))
    with pytest.raises(sopta.SoptaError, match=r"shape \(n, 3\).*x\[None, :\]"):
        net.partial_fit(np.zeros(3))
    with pytest.raises(sopta.SoptaError, match="sample 1 contains NaN"):
        net.partial_fit(np.array([[0.0, 0.0, 0.0], [0.0, np.nan, 0.0]]))
    assert net.samples_seen == 0
    net.partial_fit(np.eye(3))
    with pytest.raises(sopta.SoptaError, match=r"shape \(3,\)"):
        net.winner(np.zeros(4))
    with pytest.raises(sopta.SoptaError, match=r"shape \(3,\)"):
        net.winner(np.zeros((1, 3)))
    with pytest.raises(sopta.SoptaError, match="NaN"):
        net.winner(np.array([0.0, np.inf, 0.0]))
    with pytest.raises(sopta.SoptaError, match="out of range"):
        net.activation(np.zeros(3), 5)


@pytest.mark.parametrize(
    "values",
    [
        {"eps_b": 0.0},
        {"eps_n": 1.5},
        {"max_nodes": 1},
        {"insertion_interval": 0},
        {"d": 0.0},
        {"lambda": 100},
        {"backend": "cuda"},
    ],
)
def test_bad_config_values_are_refused(values: dict[str, object]) -> None:
    with pytest.raises(ValidationError):
        GNGConfig(**values)  # type: ignore[arg-type]


# -- persistence -----------------------------------------------------------------------------
def test_save_load_round_trip_is_exact(tmp_path: Path) -> None:
    net, _ = trained()
    net.save(tmp_path / "gng.npz")
    back = GrowingNeuralGas.load(tmp_path / "gng.npz")
    assert same_network(net, back)
    assert back.config == net.config and back.samples_seen == net.samples_seen


def test_continuing_from_a_saved_network_equals_never_stopping(tmp_path: Path) -> None:
    data = np.random.default_rng(8).normal(size=(3000, 4))
    values = {"max_nodes": 25, "insertion_interval": 40, "max_edge_age": 10}
    straight = gng(4, **values)
    straight.partial_fit(data)
    for cut in (1, 2, 1234):
        first = gng(4, **values)
        first.partial_fit(data[:cut])
        first.save(tmp_path / f"cut{cut}.npz")
        resumed = GrowingNeuralGas.load(tmp_path / f"cut{cut}.npz")
        resumed.partial_fit(data[cut:])
        assert same_network(straight, resumed), cut


def test_an_empty_network_round_trips(tmp_path: Path) -> None:
    gng(3).save(tmp_path / "empty.npz")
    back = GrowingNeuralGas.load(tmp_path / "empty.npz")
    assert back.n_units == 0 and back.dim == 3


def test_corrupted_and_foreign_files_are_refused(tmp_path: Path) -> None:
    net, _ = trained()
    good = tmp_path / "gng.npz"
    net.save(good)
    torn = tmp_path / "torn.npz"
    torn.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 2])
    with pytest.raises(sopta.SoptaError, match="corrupted"):
        GrowingNeuralGas.load(torn)
    text = tmp_path / "notes.npz"
    text.write_text("not a state file")
    with pytest.raises(sopta.SoptaError):
        GrowingNeuralGas.load(text)
    FakeFeatureLearner(np.eye(2)).save(tmp_path / "fake.npz")
    with pytest.raises(sopta.SoptaError, match="'fake' feature_learner, expected 'gng'"):
        GrowingNeuralGas.load(tmp_path / "fake.npz")
    np.savez(tmp_path / "plain.npz", prototypes=np.eye(2))
    with pytest.raises(sopta.SoptaError, match="not a sopta state file"):
        GrowingNeuralGas.load(tmp_path / "plain.npz")
    with pytest.raises(sopta.SoptaError, match="no such file"):
        GrowingNeuralGas.load(tmp_path / "missing.npz")


def tampered(tmp_path: Path, net: GrowingNeuralGas, **changes: object) -> Path:
    n = net.n_units
    arrays = {
        "prototypes": np.array(net.prototypes),
        "errors": net.errors,
        "edge_ages": net._age[:n, :n].copy(),
    }
    meta = {
        "state_version": 1,
        "config": net.config.model_dump(mode="json"),
        "dim": net.dim,
        "adaptation_steps": net.adaptation_steps,
        "samples_seen": net.samples_seen,
    }
    for key, value in changes.items():
        (arrays if key in arrays else meta)[key] = value  # type: ignore[index]
    path = tmp_path / "tampered.npz"
    sopta.save_state(path, kind="feature_learner", name="gng", arrays=arrays, meta=meta)
    return path


def test_inconsistent_state_files_are_refused(tmp_path: Path) -> None:
    net, _ = trained()
    GrowingNeuralGas.load(tampered(tmp_path, net))  # the helper itself writes a valid file
    ages = net._age[: net.n_units, : net.n_units].copy()
    ages[0, :] = -1
    ages[:, 0] = -1
    asymmetric = net._age[: net.n_units, : net.n_units].copy()
    asymmetric[0, 1], asymmetric[1, 0] = 3, 4
    cases = {
        "has no edge": {"edge_ages": ages},
        "not symmetric": {"edge_ages": asymmetric},
        "inconsistent": {"dim": 5},
        "invalid config": {"config": {"type": "gng", "eps_b": 7}},
        "layout version": {"state_version": 99},
        "non-finite": {"prototypes": np.full_like(np.array(net.prototypes), np.nan)},
        "dtype": {"edge_ages": ages.astype(np.float64)},
        "samples seen": {"samples_seen": 3},
    }
    for message, change in cases.items():
        with pytest.raises(sopta.SoptaError, match=message):
            GrowingNeuralGas.load(tampered(tmp_path, net, **change))


# -- registry --------------------------------------------------------------------------------
def test_registered_with_a_loader(tmp_path: Path) -> None:
    registry = sopta.get_registry()
    component = registry.get("feature_learner", "gng")
    assert component.spec.config_model is GNGConfig
    with pytest.raises(sopta.SoptaError, match="observation_size"):
        registry.build("feature_learner", GNGConfig())
    net = registry.build(
        "feature_learner", GNGConfig(max_nodes=8), sopta.BuildContext(observation_size=4)
    )
    assert isinstance(net, GrowingNeuralGas) and net.dim == 4 and net.max_units == 8
    net.partial_fit(np.random.default_rng(0).normal(size=(300, 4)))
    net.save(tmp_path / "f.npz")
    assert component.spec.load is not None
    assert same_network(component.spec.load(tmp_path / "f.npz"), net)


# -- real T-maze scans -----------------------------------------------------------------------
class ScanRecorder(FakeFeatureLearner):
    def __init__(self, dim: int) -> None:
        super().__init__(np.zeros((1, dim)))
        self.batches: list[np.ndarray] = []

    def partial_fit(self, samples: np.ndarray) -> None:
        self.batches.append(np.array(samples))


def explore_tmaze(learner: sopta.FeatureLearner, seed: int, steps: int) -> sopta.World:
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
    return world  # type: ignore[no-any-return]


def test_learns_the_tmaze_with_the_paper_parameters() -> None:
    """The reproduction's GNG (40 units) after a 50,000-step walk with restarts: held-out scans
    are ~10 m from their winner (measured 9.8-10.1 over seeds 0-3), against ~30 m between two
    random scans of the maze."""
    held_out = ScanRecorder(180)
    explore_tmaze(held_out, seed=100, steps=5000)
    test = np.concatenate(held_out.batches)
    net = gng(180, eps_b=0.05, eps_n=0.0006, insertion_interval=200, max_edge_age=100, max_nodes=40)
    explore_tmaze(net, seed=0, steps=50_000)
    assert net.n_units == 40 and net.graph_problem() is None
    assert net.quantization_error(test) < 11.0
    shuffled = np.random.default_rng(0).permutation(test)
    assert np.linalg.norm(test - shuffled, axis=1).mean() > 25.0
