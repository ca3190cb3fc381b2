"""The clone-structured cognitive graph (plugin ``clone_graph``) on synthetic aliased worlds.

The worlds are rings of places with two options (one place clockwise, one counter-clockwise) in
which several places show the same view, so that only the history tells them apart. Known
answers: the true HMM of the world (one clone per place) bounds how well the next view can be
predicted, a first-order model of the views (one clone per view) is what the clones must beat,
and on a noiseless ring the filtered clone must name the place.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import sopta
from sopta_plugins.causal_map import TransitionCounts
from sopta_plugins.clone_graph import CloneGraph
from sopta_plugins.clone_graph._kernels import (
    Sequences,
    e_step,
    e_step_numpy,
    viterbi_counts,
    viterbi_counts_numpy,
)

#: two runs of three look-alike places (view 1) on a ring of ten
RING = np.array([0, 1, 1, 1, 2, 3, 1, 1, 1, 4])
N_VIEWS = 5


@dataclass(frozen=True)
class Episode:
    views: np.ndarray
    options: np.ndarray
    places: np.ndarray  # the truth, which the model never sees


def walk(rng: np.random.Generator, episodes: int, length: int, slip: float) -> list[Episode]:
    """Random option walks on RING from random places; an option fails (the robot stays) with
    probability ``slip``."""
    out = []
    for _ in range(episodes):
        place = int(rng.integers(len(RING)))
        places, options = [place], []
        for _ in range(length):
            option = int(rng.integers(2))
            if rng.random() >= slip:
                place = (place + (1 if option == 0 else -1)) % len(RING)
            places.append(place)
            options.append(option)
        out.append(Episode(RING[np.array(places)], np.array(options), np.array(places)))
    return out


def true_model(slip: float) -> CloneGraph:
    """The world's own HMM: place p is clone (number of earlier places with its view) of its
    view."""
    clones = int(np.bincount(RING).max())
    model = CloneGraph(N_VIEWS, 2, n_clones=clones, pseudocount=0.0)
    index = np.zeros(len(RING), dtype=np.int64)
    seen: Counter[int] = Counter()
    for place, view in enumerate(RING):
        index[place] = seen[view]
        seen[view] += 1
    hidden = RING * clones + index
    T = np.zeros_like(model.T)
    for place in range(len(RING)):
        for option, move in ((0, 1), (1, -1)):
            T[option, hidden[place], hidden[(place + move) % len(RING)]] += 1.0 - slip
            T[option, hidden[place], hidden[place]] += slip
    model.T = T
    pi = np.zeros(model.n_hidden)
    pi[hidden] = 1.0 / len(RING)
    model.pi = pi
    return model


def per_execution(model: CloneGraph, episodes: list[Episode]) -> float:
    seqs = model.sequences(episodes)
    return model.log_likelihood(seqs) / seqs.n_transitions


def filtered(model: CloneGraph, episode: Episode) -> list[int]:
    places = [model.reset(int(episode.views[0]))]
    for option, view in zip(episode.options, episode.views[1:], strict=True):
        places.append(model.step(int(option), int(view)))
    return places


def purity(model: CloneGraph, episodes: list[Episode], skip: int = 0) -> float:
    """Share of (filtered clone, true place) pairs whose place is its clone's most frequent
    one: 1 when every clone names one place."""
    by_clone: dict[int, Counter[int]] = {}
    for episode in episodes:
        for clone, place in list(zip(filtered(model, episode), episode.places, strict=True))[skip:]:
            by_clone.setdefault(clone, Counter())[int(place)] += 1
    return sum(max(c.values()) for c in by_clone.values()) / sum(
        sum(c.values()) for c in by_clone.values()
    )


@pytest.fixture(scope="module")
def noisy() -> tuple[list[Episode], list[Episode]]:
    rng = np.random.default_rng(0)
    return walk(rng, 50, 40, slip=0.1), walk(rng, 20, 40, slip=0.1)


@pytest.fixture(scope="module")
def trained_noisy(noisy: tuple[list[Episode], list[Episode]]) -> CloneGraph:
    model = CloneGraph(N_VIEWS, 2, n_clones=8, pseudocount=0.1)
    model.fit(noisy[0], np.random.default_rng(1))
    return model


def test_held_out_next_view_beats_a_first_order_view_model(noisy, trained_noisy):
    train, test = noisy
    first_order = CloneGraph(N_VIEWS, 2, n_clones=1, pseudocount=0.1)
    first_order.fit(train, np.random.default_rng(1))
    clones = per_execution(trained_noisy, test)
    views = per_execution(first_order, test)
    best = per_execution(true_model(slip=0.1), test)
    # measured: true -0.355, clones -0.40, first order -0.71 nats per execution
    assert clones > views + 0.2
    assert clones > best - 0.1


def test_filtering_tells_look_alike_places_apart():
    rng = np.random.default_rng(3)
    train, test = walk(rng, 40, 40, slip=0.0), walk(rng, 20, 40, slip=0.0)
    model = CloneGraph(N_VIEWS, 2, n_clones=8, pseudocount=0.01)
    model.fit(train, np.random.default_rng(4))
    first_order = CloneGraph(N_VIEWS, 2, n_clones=1)
    first_order.fit(train, np.random.default_rng(4))
    # after a few options the history has told the six places of view 1 apart
    assert purity(model, test, skip=5) > 0.99
    assert purity(first_order, test, skip=5) < 0.6
    # and then the next view is predicted with near certainty (a noiseless ring)
    hits = []
    for episode in test:
        model.reset(int(episode.views[0]))
        for t, (option, view) in enumerate(zip(episode.options, episode.views[1:], strict=True)):
            if t >= 5:
                hits.append(model.predict_views(int(option))[view])
            model.step(int(option), int(view))
    assert np.mean(hits) > 0.95


def test_em_and_viterbi_objectives_do_not_decrease(noisy):
    for pseudocount in (0.0, 0.1):
        model = CloneGraph(N_VIEWS, 2, n_clones=6, pseudocount=pseudocount, tolerance=-np.inf)
        model.em_iterations = 30
        report = model.fit(noisy[0], np.random.default_rng(2))
        for phase in ("em_objective", "viterbi_objective"):
            values = np.array(report[phase])
            assert len(values) >= 2, phase
            assert np.all(np.diff(values) >= -1e-9), (pseudocount, phase, values)
        # EM's objective is the log-likelihood when there is no prior
        assert report["em_iterations"] == 30
        assert report["viterbi_iterations"] == model.viterbi_iterations


def test_predict_views_is_the_filters_next_view_distribution(noisy, trained_noisy):
    model = trained_noisy
    episode = noisy[1][0]
    model.reset(int(episode.views[0]))
    total = 0.0
    for option, view in zip(episode.options, episode.views[1:], strict=True):
        before = model.belief()
        prediction = model.predict_views(int(option))
        assert prediction.shape == (N_VIEWS,)
        assert prediction.sum() == pytest.approx(1.0)
        np.testing.assert_array_equal(model.belief(), before)  # changes nothing
        total += np.log(prediction[view])
        model.step(int(option), int(view))
    # the sum of the predicted log-probabilities is the forward pass's likelihood
    single = model.sequences([episode])
    start = np.log(model.pi[int(episode.views[0]) * model.n_clones :][: model.n_clones].sum())
    assert total + start == pytest.approx(model.log_likelihood(single))


def test_kernels_agree_with_the_numpy_references():
    rng = np.random.default_rng(5)
    n_views, n_options, n_clones = 4, 3, 5
    episodes = [
        (rng.integers(n_views, size=n + 1), rng.integers(n_options, size=n)) for n in (0, 1, 7, 30)
    ]
    seqs = Sequences.from_episodes(episodes, n_views, n_options)
    hidden = n_views * n_clones
    T = rng.random((n_options, hidden, hidden))
    T /= T.sum(axis=2, keepdims=True)
    pi = rng.random(hidden)
    pi /= pi.sum()
    fast, slow = e_step(T, pi, seqs, n_clones), e_step_numpy(T, pi, seqs, n_clones)
    np.testing.assert_allclose(fast[0], slow[0], atol=1e-12)
    np.testing.assert_allclose(fast[1], slow[1], atol=1e-12)
    assert fast[2] == pytest.approx(slow[2], abs=1e-9)
    # every execution's expected counts sum to one
    assert fast[0].sum() == pytest.approx(seqs.n_transitions)
    hard, plain = viterbi_counts(T, pi, seqs, n_clones), viterbi_counts_numpy(T, pi, seqs, n_clones)
    np.testing.assert_array_equal(hard[0], plain[0])
    np.testing.assert_array_equal(hard[3], plain[3])
    assert hard[2] == pytest.approx(plain[2], abs=1e-9)
    # the decoded path shows the views it decodes
    np.testing.assert_array_equal(hard[3] // n_clones, seqs.views)


def test_both_backends_fit_the_same_model(noisy):
    train = noisy[0][:10]
    models = []
    for accelerate in (True, False):
        model = CloneGraph(N_VIEWS, 2, n_clones=4, em_iterations=10, accelerate=accelerate)
        model.fit(train, np.random.default_rng(7))
        models.append(model)
    np.testing.assert_allclose(models[0].T, models[1].T, atol=1e-9)


def test_the_same_seed_gives_the_same_model(noisy):
    fits = []
    for _ in range(2):
        model = CloneGraph(N_VIEWS, 2, n_clones=4, em_iterations=10)
        fits.append((model.fit(noisy[0], np.random.default_rng(8)), model.T))
    assert fits[0][0] == fits[1][0]
    np.testing.assert_array_equal(fits[0][1], fits[1][1])


def test_save_and_load_without_pickle(tmp_path, noisy, trained_noisy):
    path = tmp_path / "places.npz"
    trained_noisy.save(path)
    with np.load(path, allow_pickle=False) as data:  # plain arrays only
        assert {"T", "pi"} <= set(data.files)
    loaded = CloneGraph.load(path)
    assert loaded.config() == trained_noisy.config()
    episode = noisy[1][1]
    assert filtered(loaded, episode) == filtered(trained_noisy, episode)
    np.testing.assert_array_equal(loaded.predict_views(0), trained_noisy.predict_views(0))


def test_a_foreign_or_corrupted_file_is_refused(tmp_path, trained_noisy):
    path = tmp_path / "places.npz"
    trained_noisy.save(path)
    broken = tmp_path / "broken.npz"
    broken.write_bytes(path.read_bytes()[:200])
    with pytest.raises(sopta.SoptaError, match=r"broken\.npz"):
        CloneGraph.load(broken)
    other = tmp_path / "other.npz"
    sopta.save_state(other, kind="learner", name="clone_graph", arrays={})
    with pytest.raises(sopta.SoptaError, match="expected a place_model"):
        CloneGraph.load(other)
    # arrays that are not probabilities, or of the wrong shape
    bad = tmp_path / "bad.npz"
    T = trained_noisy.T.copy()
    T[0, 0, 0] = -1.0
    sopta.save_state(
        bad,
        kind="place_model",
        name="clone_graph",
        arrays={"T": T, "pi": trained_noisy.pi},
        meta=trained_noisy.config(),
    )
    with pytest.raises(sopta.SoptaError, match="'T' is not a table of probabilities"):
        CloneGraph.load(bad)
    wrong = tmp_path / "wrong.npz"
    sopta.save_state(
        wrong,
        kind="place_model",
        name="clone_graph",
        arrays={"T": T[:1], "pi": trained_noisy.pi},
        meta=trained_noisy.config(),
    )
    with pytest.raises(sopta.SoptaError, match="shape"):
        CloneGraph.load(wrong)


def test_bad_episodes_and_calls_raise_clear_errors():
    model = CloneGraph(N_VIEWS, 2, n_clones=2)
    with pytest.raises(sopta.SoptaError, match=r"episode 1: a view lies outside 0 \.\. 4"):
        model.fit(
            [
                Episode(np.array([0, 1]), np.array([0]), np.array([0, 1])),
                Episode(np.array([0, 5]), np.array([0]), np.array([0, 1])),
            ],
            np.random.default_rng(0),
        )
    with pytest.raises(sopta.SoptaError, match="episode 0: needs n \\+ 1 views"):
        model.fit(
            [Episode(np.array([0, 1]), np.array([0, 1]), np.array([0]))], np.random.default_rng(0)
        )
    with pytest.raises(sopta.SoptaError, match="reset"):
        model.step(0, 1)
    model.reset(0)
    with pytest.raises(sopta.SoptaError, match="option 2 outside"):
        model.predict_views(2)
    with pytest.raises(sopta.SoptaError, match="more than 20000000"):
        CloneGraph(10_000, 4, n_clones=10)


# -- as the topological level of a real run --------------------------------------------------
ROOT = Path(__file__).resolve().parents[1]
SOPTA = str(Path(sys.executable).with_name("sopta"))
SMALL = [
    "runs=1",
    "episodes=3",
    "agent.explorer.steps=3000",
    "agent.explorer.restart_every=300",
    "agent.place_exploration_episodes=2",
    "agent.places={type: clone_graph, n_clones: 3, em_iterations: 5, viterbi_iterations: 2}",
]


def test_a_run_learns_over_the_clone_graphs_places(tmp_path):
    out = tmp_path / "out"
    done = subprocess.run(
        [
            SOPTA,
            "run",
            str(ROOT / "configs" / "sopta.yaml"),
            *SMALL,
            "--conditions",
            "options",
            "--workers",
            "1",
            "--quiet",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    result = json.loads((out / "conditions" / "options" / "run-0" / "result.json").read_text())
    fit = result["places_fit"]
    assert fit["model"] == "clone_graph" and fit["episodes"] == 2
    assert fit["executions"] > 0 and 0 < fit["clones_used"] <= 40 * 3
    assert np.all(np.diff(fit["em_objective"]) >= -1e-9)
    quality = result["place_quality"]
    assert quality["held_out_executions"] == 0 or np.isfinite(quality["view_loglik"])
    # the causal map's states are the places: clone indices, beyond the 40 views
    causal = TransitionCounts.load(out / "conditions" / "options" / "run-0" / "causal_map.npz")
    assert causal.n_states == 40 * 3


def test_bad_clone_graph_configs_are_refused_with_the_key(tmp_path):
    for value, words in (
        ("{type: clone_graph, n_clones: 0}", "n_clones"),
        ("{type: clone_graph, pseudocount: -1}", "pseudocount"),
    ):
        done = subprocess.run(
            [
                SOPTA,
                "run",
                str(ROOT / "configs" / "sopta.yaml"),
                f"agent.places={value}",
                *SMALL[:4],
                "--conditions",
                "options",
                "--quiet",
                "--out",
                str(tmp_path / "bad"),
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert done.returncode == 2, (value, done.stderr)
        assert done.stderr.startswith("sopta: error:") and words in done.stderr, done.stderr
        assert "Traceback" not in done.stderr


def test_the_benchmark_runs_and_returns_sane_records():
    import sopta_plugins.clone_graph as plugin

    [bench] = plugin.sopta_benchmarks()
    assert bench.name == "clone_graph"
    records = bench.run(True)
    assert len(records) == 2
    for record in records:
        assert record.unit == "executions/s" and record.value > 0
        assert record.baseline == "numpy reference" and record.baseline_value
        assert record.ratio == pytest.approx(record.value / record.baseline_value)


def test_the_conformance_kit_passes():
    import sopta.testing
    import sopta_plugins.clone_graph as plugin

    check = getattr(sopta.testing, "check_place_model", None)
    if check is None:  # the kit's place-model checks landed on main after this branch's merge
        pytest.skip("sopta.testing.check_place_model is not in this checkout")
    results = check(plugin.sopta_place_models()[0])
    assert results and all(r.status == "passed" for r in results)
