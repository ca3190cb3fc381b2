"""``sopta bench features``: feature-learner speed and quality on real T-maze laser scans.

The scans come from the registry's ``laser_maze`` world (``map: tmaze``) explored by the
registry's ``random_walk`` explorer (restarts every 500 steps, as in the paper reproduction);
``gng`` and ``som`` are built through the registry too, so this plugin imports no other plugin.
Every baseline is measured in the same run on the same scans:

* GNG training (100 units) against the GNG's own numpy reference backend;
* SOM training (10x10) against MiniSom 2.3.6's online ``train`` (when installed; else against
  the SOM's numpy reference), MiniSom given the same initial prototypes and the same schedule;
* one ``winner(x)`` call per scan, against a per-call numpy argmin (GNG) and MiniSom's
  ``winner`` (SOM);
* quantization and topographic errors of the trained maps, beside MiniSom's.

Throughputs are medians over repeats with the slowest and fastest sample (``sopta.bench``).

Throughputs are medians over repeats with the slowest and fastest sample (``sopta.bench``).

Targets on the project's 2-core machine (docs/features.md): GNG >= 50,000 samples/s, SOM >= 3x
MiniSom, winner >= 300,000 lookups/s for 100 units. The records carry the measured figures
whether or not a target is met.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import sopta
from sopta import FloatArray, IntArray
from sopta.bench import BenchRecord, Rate, measure, ratio_record

__all__ = ["collect_tmaze_scans", "measure_feature_learners", "run_features_benchmark"]

FULL_SCANS = 20_000
QUICK_SCANS = 2_000
LOOKUP_SCANS = 1_000
MINISOM_VERSION = "2.3.6"


def _config(kind: str, name: str, **values: Any) -> sopta.ComponentConfig:
    registry = sopta.get_registry()
    components = registry.components(kind)
    if name not in components:
        raise sopta.SoptaError(
            f"the features benchmark needs the {kind} {name!r}: "
            + registry.unknown_message(kind, name)
        )
    return components[name].spec.config_model(**values)


class _ScanRecorder(sopta.FeatureLearner):
    """Keeps every scan the explorer feeds it and learns nothing: the walk's sensations, as the
    real feature learners would see them (a plugin of its own, not the test kit's recorder)."""

    def __init__(self, dim: int) -> None:
        self.dim = dim
        self.batches: list[FloatArray] = []

    @property
    def n_units(self) -> int:
        return 0

    @property
    def max_units(self) -> int:
        return 0

    @property
    def prototypes(self) -> FloatArray:
        return np.zeros((0, self.dim))

    def partial_fit(self, samples: FloatArray) -> None:
        self.batches.append(sopta.checked_samples(samples, self.dim, "scan recorder").copy())

    def winner(self, x: FloatArray) -> int:
        raise sopta.SoptaError("the scan recorder has no units")

    def save(self, path: str | Path) -> None:
        raise sopta.SoptaError("the scan recorder cannot be saved")

    @classmethod
    def load(cls, path: str | Path) -> _ScanRecorder:
        raise sopta.SoptaError("the scan recorder cannot be loaded")


def collect_tmaze_scans(n: int, seed: int = 0) -> FloatArray:
    """The first ``n`` laser scans of a random walk (restarts every 500 steps) in the
    ``laser_maze`` T-maze, shape (n, beams)."""
    registry = sopta.get_registry()
    world = registry.build("world", _config("world", "laser_maze", map="tmaze"))
    explorer = registry.build(
        "explorer", _config("explorer", "random_walk", steps=n, restart_every=500, min_coverage=0)
    )
    recorder = _ScanRecorder(world.observation_size)
    explorer.explore(world, recorder, np.random.default_rng(seed))
    return np.concatenate(recorder.batches)[:n]


def _numpy_argmin_winner(prototypes: FloatArray) -> Any:
    def winner(x: FloatArray) -> int:
        diff = prototypes - x
        return int(np.argmin(np.einsum("ij,ij->i", diff, diff)))

    return winner


def _lookup_rate(winner: Any, queries: FloatArray, repeats: int) -> Rate:
    rows = list(queries)

    def lookups() -> IntArray:
        return np.array([winner(x) for x in rows])

    return measure(lookups, len(rows), repeats=repeats)


def run_features_benchmark(quick: bool) -> list[BenchRecord]:
    """``sopta bench features``: 20,000 T-maze scans (``quick``: 2,000, fewer repeats)."""
    return measure_feature_learners(
        collect_tmaze_scans(QUICK_SCANS if quick else FULL_SCANS), quick
    )


def measure_feature_learners(scans: FloatArray, quick: bool) -> list[BenchRecord]:
    """Every record of the benchmark, measured on ``scans`` (n, dim)."""
    n = len(scans)
    repeats = 1 if quick else 5
    dim = scans.shape[1]
    queries = scans[:: max(1, n // LOOKUP_SCANS)][:LOOKUP_SCANS]
    registry = sopta.get_registry()
    ctx = sopta.BuildContext(observation_size=dim, seed=0)
    records: list[BenchRecord] = []

    # -- GNG: grow to 100 units, then time training at that size ----------------------------
    interval = 10 if quick else 100
    gng_values = {"max_nodes": 100, "insertion_interval": interval}
    gng = registry.build("feature_learner", _config("feature_learner", "gng", **gng_values), ctx)
    gng.partial_fit(scans)
    gng_rate = measure(lambda: gng.partial_fit(scans), n, repeats=repeats)
    reference = registry.build(
        "feature_learner",
        _config("feature_learner", "gng", backend="numpy", **gng_values),
        ctx,
    )
    grow = min(n, 120 * interval)
    reference.partial_fit(scans[:grow])
    chunk = scans[: max(200, n // 10)]
    reference_rate = measure(
        lambda: reference.partial_fit(chunk), len(chunk), repeats=min(repeats, 3)
    )
    records.append(
        ratio_record(
            f"gng partial_fit ({gng.n_units} units, {dim}-d)",
            gng_rate,
            "samples/s",
            f"gng numpy reference ({reference.n_units} units)",
            reference_rate,
        )
    )
    records.append(
        ratio_record(
            f"gng winner(x) ({gng.n_units} units)",
            _lookup_rate(gng.winner, queries, repeats),
            "lookups/s",
            "numpy argmin per call",
            _lookup_rate(_numpy_argmin_winner(np.array(gng.prototypes)), queries, repeats),
        )
    )

    # -- SOM: 10x10, against MiniSom with the same start and schedule -----------------------
    # both schedules linear: learning rate 0.5 -> 0.01, radius 5 -> 1 (MiniSom's
    # "linear_decay_to_one"; it takes only named radius schedules)
    som_values = {
        "rows": 10,
        "cols": 10,
        "total_steps": n,
        "learning_rate_start": 0.5,
        "learning_rate_end": 0.01,
        "sigma_start": 5.0,
        "sigma_end": 1.0,
        "decay": "linear",
        "init": "pca",
        "init_samples": min(500, n),
    }
    som = registry.build("feature_learner", _config("feature_learner", "som", **som_values), ctx)
    som.initialize(scans[: som_values["init_samples"]])
    initial = np.array(som.prototypes)
    som.partial_fit(scans)  # one pass through the whole schedule: the map the quality uses
    som_qe = som.quantization_error(scans)
    som_te = som.topographic_error(scans)
    som_rate = measure(lambda: som.partial_fit(scans), n, repeats=repeats)
    minisom = _minisom(initial, som_values, dim)
    if minisom is not None:
        minisom.train(scans, n)
        ms_qe = float(minisom.quantization_error(scans))
        ms_te = float(minisom.topographic_error(scans))
        ms_rate = measure(lambda: minisom.train(scans, n), n, warmup=0, repeats=min(repeats, 3))
        baseline = f"minisom {MINISOM_VERSION} train"
        records.append(
            ratio_record(
                f"som partial_fit (10x10, {dim}-d)", som_rate, "samples/s", baseline, ms_rate
            )
        )
    else:
        som_reference = registry.build(
            "feature_learner",
            _config("feature_learner", "som", backend="numpy", **som_values),
            ctx,
        )
        som_reference.initialize(scans[: som_values["init_samples"]])
        ref_rate = measure(
            lambda: som_reference.partial_fit(chunk), len(chunk), repeats=min(repeats, 3)
        )
        records.append(
            ratio_record(
                f"som partial_fit (10x10, {dim}-d)",
                som_rate,
                "samples/s",
                "som numpy reference (minisom not installed)",
                ref_rate,
            )
        )
    records.append(
        ratio_record(
            "som winner(x) (100 units)",
            _lookup_rate(som.winner, queries, repeats),
            "lookups/s",
            f"minisom {MINISOM_VERSION} winner" if minisom is not None else None,
            _lookup_rate(minisom.winner, queries, repeats) if minisom is not None else None,
        )
    )

    # -- quality on the training scans ------------------------------------------------------
    gng_qe = gng.quantization_error(scans)
    records.append(ratio_record(f"gng quantization error ({gng.n_units} units)", gng_qe, "m"))
    if minisom is not None:
        same = "minisom, same start and schedule"
        records.append(ratio_record("som quantization error", som_qe, "m", same, ms_qe))
        records.append(ratio_record("som topographic error", som_te, "share", same, ms_te))
    else:
        records.append(ratio_record("som quantization error", som_qe, "m"))
        records.append(ratio_record("som topographic error", som_te, "share"))
    return records


def _minisom(initial: FloatArray, values: dict[str, Any], dim: int) -> Any:
    """A MiniSom with our initial prototypes and our linear schedule, or None when MiniSom is
    not installed."""
    try:
        from minisom import MiniSom
    except ImportError:
        return None
    if values["decay"] != "linear" or values["sigma_end"] != 1.0:
        raise sopta.SoptaError("the MiniSom baseline needs a linear schedule with sigma_end 1")
    lr_end = values["learning_rate_end"]

    def lr_decay(lr0: float, t: int, total: int) -> float:
        return lr0 + (lr_end - lr0) * (min(t, total) / total)

    rows, cols = values["rows"], values["cols"]
    som = MiniSom(
        rows,
        cols,
        dim,
        sigma=values["sigma_start"],
        learning_rate=values["learning_rate_start"],
        decay_function=lr_decay,
        sigma_decay_function="linear_decay_to_one",
        neighborhood_function="gaussian",
        topology="rectangular",
        random_seed=0,
    )
    # MiniSom has no setter for the weights; unit (i, j) of its (rows, cols, dim) array is our
    # unit i * cols + j, at the same lattice distance from every other unit
    som._weights = initial.reshape(rows, cols, dim).copy()
    return som
