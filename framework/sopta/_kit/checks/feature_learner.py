"""``check_feature_learner``: the contract of :class:`sopta.FeatureLearner`."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..._base.errors import SoptaError
from ..._config.records import ComponentSpec
from ..._runtime.interfaces import BuildContext, FeatureLearner, FloatArray
from ._core import Maker, Skip, bad_state_files, expect, expect_built, expect_soptaerror
from .compiled import compiled_feature_learner_check

__all__ = ["default_samples", "feature_learner_checks"]


def default_samples(dim: int, n: int, seed: int) -> FloatArray:
    """``n`` sensations of length ``dim`` around a few places (clustered, like scans of a maze
    seen from a few spots), non-negative like ranges."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(1.0, 8.0, size=(6, dim))
    labels = rng.integers(0, len(centres), size=n)
    return np.abs(centres[labels] + rng.normal(0.0, 0.3, size=(n, dim)))


class _FeatureChecks:
    def __init__(
        self, make: Maker, spec: ComponentSpec | None, *, samples: FloatArray, seed: int
    ) -> None:
        self.make = make
        self.spec = spec
        self.samples = np.ascontiguousarray(samples, dtype=np.float64)
        self.dim = self.samples.shape[1]
        self.seed = seed

    def fresh(self) -> FeatureLearner:
        learner = self.make(BuildContext(seed=self.seed, observation_size=self.dim))
        expect_built(learner, FeatureLearner)
        return learner

    def trained(self) -> FeatureLearner:
        learner = self.fresh()
        learner.partial_fit(self.samples)
        expect(learner.n_units >= 1, "FeatureLearner.partial_fit(samples) left it with no units")
        return learner

    def load(self, learner: FeatureLearner, path: Path) -> Any:
        if self.spec is not None and self.spec.load is not None:
            return self.spec.load(path)
        return type(learner).load(path)

    # -- checks -------------------------------------------------------------------------------
    def attributes(self) -> None:
        learner = self.fresh()
        expect(
            learner.dim == self.dim,
            f"FeatureLearner.dim is {learner.dim}; the context's observation_size is {self.dim}",
        )
        n, m = learner.n_units, learner.max_units
        expect(isinstance(n, int) and isinstance(m, int), "n_units and max_units must be ints")
        expect(0 <= n <= m, f"0 <= n_units <= max_units must hold; got {n} and {m}")

    def refuses_queries_before_training(self) -> None:
        learner = self.fresh()
        if learner.n_units > 0:
            raise Skip("the learner has units before any training")
        problem = expect_soptaerror(
            lambda: learner.winner(self.samples[0]), "FeatureLearner.winner(x) with no units"
        )
        expect(problem is None, problem or "")

    def shapes(self) -> None:
        learner = self.trained()
        n, dim = learner.n_units, self.dim
        expect(n <= learner.max_units, f"n_units {n} exceeds max_units {learner.max_units}")
        prototypes = learner.prototypes
        expect(
            isinstance(prototypes, np.ndarray)
            and prototypes.dtype == np.float64
            and prototypes.shape == (n, dim),
            f"FeatureLearner.prototypes must be float64 ({n}, {dim}); got "
            f"{getattr(prototypes, 'dtype', type(prototypes))} {np.shape(prototypes)}",
        )
        x = self.samples[0]
        winner = learner.winner(x)
        expect(
            isinstance(winner, (int, np.integer)) and 0 <= winner < n,
            f"FeatureLearner.winner(x) must be an int in 0..{n - 1}; got {winner!r}",
        )
        winners = learner.winners(self.samples)
        expect(
            isinstance(winners, np.ndarray)
            and winners.dtype == np.int64
            and winners.shape == (len(self.samples),),
            f"FeatureLearner.winners(samples) must be int64 ({len(self.samples)},); got "
            f"{getattr(winners, 'dtype', type(winners))} {np.shape(winners)}",
        )
        activations = learner.activations(x)
        expect(
            isinstance(activations, np.ndarray)
            and activations.dtype == np.float64
            and activations.shape == (n,),
            f"FeatureLearner.activations(x) must be float64 ({n},); got {np.shape(activations)}",
        )
        error = learner.quantization_error(self.samples)
        expect(
            isinstance(error, float) and error >= 0.0,
            f"FeatureLearner.quantization_error must be a float >= 0; got {error!r}",
        )

    def queries_agree_with_numpy(self) -> None:
        learner = self.trained()
        # distances in the learner's own space: the sensations themselves unless it encodes
        # them (FeatureLearner.encode and unit_codes)
        w = np.array(learner.unit_codes)
        z = np.array(learner.encode(self.samples))
        expect(
            z.ndim == 2
            and w.ndim == 2
            and z.shape[1] == w.shape[1]
            and len(z) == len(self.samples),
            f"FeatureLearner.encode(samples) has shape {z.shape} and unit_codes {w.shape}: they "
            f"must be ({len(self.samples)}, k) and ({learner.n_units}, k)",
        )
        d2 = ((z[:, None, :] - w[None, :, :]) ** 2).sum(axis=2)
        nearest = d2.min(axis=1)
        winners = np.asarray(learner.winners(self.samples))
        chosen = d2[np.arange(len(d2)), winners]
        bad = np.flatnonzero(chosen > nearest * (1 + 1e-9) + 1e-12)
        expect(
            len(bad) == 0,
            f"FeatureLearner.winners(samples) is not the nearest prototype for {len(bad)} of "
            f"{len(d2)} samples (first: sample {bad[0] if len(bad) else 0})",
        )
        for i in range(0, len(self.samples), max(1, len(self.samples) // 20)):
            x = self.samples[i]
            expect(
                learner.winner(x) == winners[i],
                f"FeatureLearner.winner(samples[{i}]) = {learner.winner(x)} but winners(samples)"
                f"[{i}] = {winners[i]}",
            )
            expected = -np.sqrt(d2[i])
            got = learner.activations(x)
            expect(
                np.allclose(got, expected, rtol=1e-9, atol=1e-9),
                f"FeatureLearner.activations(samples[{i}]) is not -||x - w_i|| (largest "
                f"difference {np.abs(got - expected).max():.3g})",
            )
            unit = int(np.argmax(expected))
            expect(
                np.isclose(learner.activation(x, unit), expected[unit], rtol=1e-9, atol=1e-9),
                f"FeatureLearner.activation(x, {unit}) differs from activations(x)[{unit}]",
            )
        error = learner.quantization_error(self.samples)
        expect(
            np.isclose(error, np.sqrt(nearest).mean(), rtol=1e-9, atol=1e-9),
            f"FeatureLearner.quantization_error is {error}, the mean distance to the winners is "
            f"{np.sqrt(nearest).mean()}",
        )

    def prototypes_are_read_only(self) -> None:
        learner = self.trained()
        before = np.array(learner.prototypes)
        view = learner.prototypes
        try:
            view[0, 0] += 1.0
        except ValueError:
            return  # read-only: the best answer
        expect(
            np.array_equal(learner.prototypes, before),
            "writing into the array FeatureLearner.prototypes returned changed the learner "
            "(return a read-only array or a copy)",
        )

    def queries_change_nothing(self) -> None:
        learner = self.trained()
        before, units = np.array(learner.prototypes), learner.n_units
        x = self.samples[1]
        learner.winner(x)
        learner.winners(self.samples)
        learner.activations(x)
        learner.activation(x, 0)
        learner.quantization_error(self.samples)
        expect(
            learner.n_units == units and np.array_equal(learner.prototypes, before),
            "a query (winner, winners, activations, activation, quantization_error) changed "
            "the prototypes",
        )

    def refuses_bad_input(self) -> None:
        learner = self.trained()
        dim = self.dim
        nan_samples = self.samples[:3].copy()
        nan_samples[1, 0] = np.nan
        nan_x = self.samples[0].copy()
        nan_x[0] = np.nan
        calls: list[tuple[str, Callable[[], object]]] = [
            (
                f"partial_fit of shape (3, {dim + 1})",
                lambda: learner.partial_fit(np.ones((3, dim + 1))),
            ),
            (f"partial_fit of shape ({dim},)", lambda: learner.partial_fit(np.ones(dim))),
            ("partial_fit with a NaN sample", lambda: learner.partial_fit(nan_samples)),
            (f"winner(x) of length {dim + 1}", lambda: learner.winner(np.ones(dim + 1))),
            ("winner(x) with NaN", lambda: learner.winner(nan_x)),
            (f"activations(x) of length {dim + 1}", lambda: learner.activations(np.ones(dim + 1))),
            (f"winners of shape (3, {dim + 1})", lambda: learner.winners(np.ones((3, dim + 1)))),
        ]
        found = [expect_soptaerror(call, f"FeatureLearner.{what}") for what, call in calls]
        problems = [p for p in found if p is not None]
        expect(not problems, "; ".join(problems))

    def batch_boundaries_change_nothing(self) -> None:
        whole = self.trained()
        pieces = self.fresh()
        half = len(self.samples) // 2
        for row in self.samples[:5]:
            pieces.partial_fit(row[None, :])
        pieces.partial_fit(self.samples[5:half])
        pieces.partial_fit(self.samples[half:half])  # an empty batch changes nothing
        pieces.partial_fit(self.samples[half:])
        expect(
            whole.n_units == pieces.n_units and np.array_equal(whole.prototypes, pieces.prototypes),
            "partial_fit on the samples in pieces (one at a time, then halves) gave another "
            "map than partial_fit on all of them at once (training is online, in order)",
        )

    def is_seeded(self) -> None:
        a, b = self.trained(), self.trained()
        expect(
            a.n_units == b.n_units and np.array_equal(a.prototypes, b.prototypes),
            "two learners built with the same BuildContext.seed and trained on the same samples "
            "differ",
        )

    def save_load_round_trip(self) -> None:
        half = len(self.samples) // 2
        original = self.fresh()
        original.partial_fit(self.samples[:half])
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "features.npz"
            original.save(path)
            loaded = self.load(original, path)
        expect(
            isinstance(loaded, FeatureLearner),
            f"loading a saved learner gave a {type(loaded).__name__}, not a FeatureLearner",
        )
        same = (
            loaded.dim == original.dim
            and loaded.n_units == original.n_units
            and loaded.max_units == original.max_units
            and np.array_equal(loaded.prototypes, original.prototypes)
        )
        expect(same, "the loaded learner differs from the saved one (dim, units or prototypes)")
        expect(
            np.array_equal(loaded.winners(self.samples), original.winners(self.samples)),
            "the loaded learner picks other winners than the saved one",
        )
        original.partial_fit(self.samples[half:])
        loaded.partial_fit(self.samples[half:])
        expect(
            loaded.n_units == original.n_units
            and np.array_equal(loaded.prototypes, original.prototypes),
            "training the loaded learner further gave another map than training the original "
            "(save must keep everything training depends on)",
        )

    def refuses_foreign_files(self) -> None:
        learner = self.trained()
        problems = []
        with tempfile.TemporaryDirectory() as tmp:
            root = Path(tmp)
            good = root / "good.npz"
            learner.save(good)
            for what, path in bad_state_files(root, good, foreign_kind="learner"):
                problems.append(self._refused(learner, path, f"loading {what}"))
        found = [p for p in problems if p is not None]
        expect(not found, "; ".join(found))

    def _refused(self, learner: FeatureLearner, path: Path, what: str) -> str | None:
        return expect_soptaerror(lambda: self.load(learner, path), what)

    def spec_has_loader(self) -> None:
        if self.spec is None:
            raise Skip("checked through a factory, not a ComponentSpec")
        expect(
            self.spec.load is not None,
            f"ComponentSpec {self.spec.name!r} has no load=: experiments save features after "
            "exploration and load them for every task run, so this learner cannot be used",
        )


def feature_learner_checks(
    make: Maker, spec: ComponentSpec | None, *, samples: FloatArray, seed: int
) -> list[tuple[str, Callable[[], None]]]:
    if samples.ndim != 2 or len(samples) < 20:
        raise SoptaError("check_feature_learner needs samples of shape (n >= 20, dim)")
    c = _FeatureChecks(make, spec, samples=samples, seed=seed)
    return [
        ("check_feature_learner_attributes", c.attributes),
        (
            "check_feature_learner_refuses_queries_before_training",
            c.refuses_queries_before_training,
        ),
        ("check_feature_learner_shapes", c.shapes),
        ("check_feature_learner_queries_agree_with_numpy", c.queries_agree_with_numpy),
        ("check_feature_learner_prototypes_are_read_only", c.prototypes_are_read_only),
        ("check_feature_learner_queries_change_nothing", c.queries_change_nothing),
        ("check_feature_learner_refuses_bad_input", c.refuses_bad_input),
        (
            "check_feature_learner_batch_boundaries_change_nothing",
            c.batch_boundaries_change_nothing,
        ),
        ("check_feature_learner_is_seeded", c.is_seeded),
        ("check_feature_learner_save_load_round_trip", c.save_load_round_trip),
        ("check_feature_learner_refuses_foreign_files", c.refuses_foreign_files),
        ("check_feature_learner_spec_has_loader", c.spec_has_loader),
        (
            "check_feature_learner_compiled_form_agrees",
            compiled_feature_learner_check(make, samples=samples, seed=seed),
        ),
    ]
