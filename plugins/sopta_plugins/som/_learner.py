"""The Kohonen self-organizing map feature learner; the training step is in ``_kernels``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

import sopta
from sopta import FloatArray, IntArray

from . import _kernels as kernels
from ._config import SOMConfig

__all__ = ["SelfOrganizingMap", "lattice_positions", "pca_grid"]

#: version of the saved-state layout below (bump on incompatible changes)
STATE_VERSION = 1
_FLOAT64 = np.dtype(np.float64)
#: squared lattice distance up to which two units count as neighbours for the topographic
#: error: the 8 surrounding units of a rectangular lattice (as MiniSom), the 6 of a hexagonal one
_ADJACENT_D2 = {"rectangular": 2.0 + 1e-9, "hexagonal": 1.0 + 1e-9}


def lattice_positions(rows: int, cols: int, topology: str) -> FloatArray:
    """Position of each unit on the lattice, shape (rows * cols, 2) as (x, y); unit
    ``r * cols + c`` is row r, column c. Hexagonal: odd rows shifted by 1/2, rows sqrt(3)/2
    apart, so all six neighbours are at distance 1."""
    r, c = np.divmod(np.arange(rows * cols), cols)
    x = c.astype(np.float64)
    y = r.astype(np.float64)
    if topology == "hexagonal":
        x = x + 0.5 * (r % 2)
        y = y * (np.sqrt(3.0) / 2.0)
    return np.stack([x, y], axis=1)


def pca_grid(samples: FloatArray, rows: int, cols: int) -> FloatArray:
    """Prototypes on a regular grid in the plane of the first two principal components of
    ``samples``: ``w_rc = mean + a_r s1 e1 + b_c s2 e2`` with a, b evenly spaced in [-1, 1] and
    s_k the standard deviation along e_k (rows follow the first component). Signs of the
    components are fixed (largest entry positive) so the grid does not depend on the LAPACK
    build. Shape (rows * cols, dim)."""
    mean = samples.mean(axis=0)
    centred = samples - mean
    _, singular, vt = np.linalg.svd(centred, full_matrices=False)
    dim = samples.shape[1]
    axes = np.zeros((2, dim))
    spread = np.zeros(2)
    for k in range(min(2, len(singular))):
        component = vt[k]
        axes[k] = component if component[np.argmax(np.abs(component))] >= 0 else -component
        spread[k] = singular[k] / np.sqrt(max(len(samples) - 1, 1))
    a = np.linspace(-1.0, 1.0, rows) if rows > 1 else np.zeros(1)
    b = np.linspace(-1.0, 1.0, cols) if cols > 1 else np.zeros(1)
    grid_a, grid_b = np.meshgrid(a, b, indexing="ij")
    return (
        mean[None, :]
        + (grid_a.reshape(-1, 1) * spread[0]) * axes[0][None, :]
        + (grid_b.reshape(-1, 1) * spread[1]) * axes[1][None, :]
    )


class SelfOrganizingMap(sopta.FeatureLearner):
    """A Kohonen SOM over ``dim``-dimensional sensations.

    The first ``init_samples`` samples are buffered; the map is then initialised from them
    (``init``: random distinct samples or a PCA grid) and trained on them in order, so the
    result never depends on how the stream was cut into ``partial_fit`` calls. The schedule's
    step counter and the random generator are saved with the map: training resumes exactly.

    Activation of unit i for input x: ``-||x - w_i||`` (maximum 0 exactly at the prototype).
    """

    def __init__(self, config: SOMConfig, dim: int, seed: int = 0) -> None:
        if dim < 1:
            raise sopta.SoptaError(f"som: the input dimension must be >= 1, got {dim}")
        self.config = config
        self.dim = int(dim)
        self._positions = lattice_positions(config.rows, config.cols, config.topology)
        self._px = np.ascontiguousarray(self._positions[:, 0])
        self._py = np.ascontiguousarray(self._positions[:, 1])
        self._wt = np.zeros((self.dim, config.n_units))
        self._n = 0  # 0 until initialised, then rows * cols
        self._t = 0  # samples trained on (the schedule's step)
        self._pending = np.zeros((0, self.dim))
        self._rng = np.random.default_rng(seed)
        self._scratch = np.empty(config.n_units)
        self._numba = config.backend == "numba"
        self._prototypes_cache: FloatArray | None = None

    # -- sizes and state -------------------------------------------------------------------
    @property
    def n_units(self) -> int:
        """rows * cols once initialised, 0 before."""
        return self._n

    @property
    def max_units(self) -> int:
        return self.config.n_units

    @property
    def initialised(self) -> bool:
        return self._n > 0

    @property
    def prototypes(self) -> FloatArray:
        """Prototypes, shape (rows * cols, dim), unit ``r * cols + c``: a read-only snapshot."""
        self._ready()
        if self._prototypes_cache is None:
            cache = np.ascontiguousarray(self._wt.T)
            cache.flags.writeable = False
            self._prototypes_cache = cache
        return self._prototypes_cache

    @property
    def lattice(self) -> FloatArray:
        """Lattice position (x, y) of each unit, shape (rows * cols, 2)."""
        return self._positions.copy()

    @property
    def steps(self) -> int:
        """Samples trained on so far (the schedule's t)."""
        return self._t

    @property
    def learning_rate(self) -> float:
        """The learning rate the next sample will be trained with."""
        c = self.config
        return kernels.schedule_numpy(
            c.learning_rate_start, c.learning_rate_end, self._t, c.total_steps, self._exp
        )

    @property
    def sigma(self) -> float:
        """The neighbourhood radius the next sample will be trained with."""
        c = self.config
        return kernels.schedule_numpy(
            c.initial_sigma, c.sigma_end, self._t, c.total_steps, self._exp
        )

    @property
    def _exp(self) -> bool:
        return self.config.decay == "exponential"

    # -- training --------------------------------------------------------------------------
    def initialize(self, samples: FloatArray) -> None:
        """Initialise the prototypes from ``samples`` now (instead of from the first
        ``init_samples`` of the stream); anything buffered so far is then trained on."""
        data = self._check_samples(samples)
        if self.initialised:
            raise sopta.SoptaError("som: the map is already initialised")
        self._initialise_from(data)
        pending, self._pending = self._pending, np.zeros((0, self.dim))
        self._train(pending)

    def partial_fit(self, samples: FloatArray) -> None:
        """Train online on ``samples`` (n, dim), one at a time in order."""
        data = self._check_samples(samples)
        if not self.initialised:
            need = self.config.init_samples - len(self._pending)
            self._pending = np.concatenate([self._pending, data[:need]])
            data = data[need:]
            if len(self._pending) < self.config.init_samples:
                return
            pending, self._pending = self._pending, np.zeros((0, self.dim))
            self._initialise_from(pending)
            self._train(pending)
        self._train(data)

    def _initialise_from(self, data: FloatArray) -> None:
        c = self.config
        if c.init == "pca":
            if len(data) < 2:
                raise sopta.SoptaError("som: PCA initialisation needs at least 2 samples")
            prototypes = pca_grid(data, c.rows, c.cols)
        else:
            if len(data) < 1:
                raise sopta.SoptaError("som: initialisation needs at least 1 sample")
            chosen = self._rng.choice(len(data), size=c.n_units, replace=len(data) < c.n_units)
            prototypes = data[chosen]
        self._wt[:] = prototypes.T
        self._n = c.n_units
        self._prototypes_cache = None

    def _train(self, data: FloatArray) -> None:
        if len(data) == 0:
            return
        c = self.config
        fit = kernels.fit_numba if self._numba else kernels.fit_numpy
        self._t = int(
            fit(
                self._wt,
                self._px,
                self._py,
                np.ascontiguousarray(data),
                self._t,
                c.total_steps,
                c.learning_rate_start,
                c.learning_rate_end,
                c.initial_sigma,
                c.sigma_end,
                self._exp,
            )
        )
        self._prototypes_cache = None

    # -- queries ---------------------------------------------------------------------------
    def winner(self, x: FloatArray) -> int:
        """Index of the unit nearest to ``x`` (lowest index on ties)."""
        if self._numba:
            # called every primitive step: three attribute tests here, the rest in the kernel
            if type(x) is not np.ndarray or x.ndim != 1 or x.dtype is not _FLOAT64:
                x = self._check_input(x)
            best: int = kernels.winner_numba(self._wt, self._n, x, self._scratch)
            if best >= 0:
                return best
            if best == kernels.WRONG_LENGTH:
                self._check_input(x)
            if best == kernels.NO_UNITS:
                self._ready()
        else:
            self._ready()
            best = kernels.winner_numpy(self._wt, self._check_input(x))
            if best >= 0:
                return best
        raise sopta.SoptaError("som: the input contains NaN or infinite values")

    def two_winners(self, x: FloatArray) -> tuple[int, int]:
        """The nearest and the second-nearest unit to ``x``."""
        self._ready()
        x = self._check_input(x)
        if self._numba:
            s1, s2 = kernels.two_winners_numba(self._wt, self._n, x, self._scratch)
        else:
            s1, s2 = kernels.two_winners_numpy(self._wt, x)
        if s1 < 0:
            raise sopta.SoptaError("som: the input contains NaN or infinite values")
        return int(s1), int(s2)

    def second_winner(self, x: FloatArray) -> int:
        return self.two_winners(x)[1]

    def winners(self, samples: FloatArray) -> IntArray:
        return self._winners(samples)[0]

    def activations(self, x: FloatArray) -> FloatArray:
        """``-||x - w_i||`` for every unit i."""
        self._ready()
        x = self._check_input(x)
        if self._numba:
            return kernels.activations_numba(self._wt, self._n, x)
        return kernels.activations_numpy(self._wt, x)

    def activation(self, x: FloatArray, unit: int) -> float:
        """``-||x - w_unit||`` (the same number as ``activations(x)[unit]``)."""
        if not 0 <= unit < self.config.n_units:
            raise sopta.SoptaError(f"som: unit {unit} out of range 0..{self.config.n_units - 1}")
        return float(self.activations(x)[unit])

    def quantization_error(self, samples: FloatArray) -> float:
        """Mean distance from each sample to its winner's prototype."""
        _, min_d2 = self._winners(samples)
        return float(np.sqrt(min_d2).mean()) if len(min_d2) else 0.0

    def topographic_error(self, samples: FloatArray) -> float:
        """Share of samples whose nearest and second-nearest units are not lattice neighbours
        (8-neighbourhood on the rectangular lattice, 6 on the hexagonal one)."""
        self._ready()
        data = self._check_samples(samples)
        if len(data) == 0:
            return 0.0
        adjacent = _ADJACENT_D2[self.config.topology]
        count = (
            kernels.topographic_errors_numba if self._numba else kernels.topographic_errors_numpy
        )(self._wt, self._px, self._py, data, adjacent)
        return float(count) / len(data)

    def _winners(self, samples: FloatArray) -> tuple[IntArray, FloatArray]:
        self._ready()
        data = self._check_samples(samples)
        if self._numba:
            min_d2 = np.empty(len(data))
            return kernels.winners_numba(self._wt, self._n, data, min_d2), min_d2
        return kernels.winners_numpy(self._wt, data)

    # -- persistence -----------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write the map, its config, schedule step, buffered samples and random-generator
        state to ``path`` (safe npz, no pickle)."""
        sopta.save_state(
            path,
            kind="feature_learner",
            name="som",
            arrays={
                "prototypes": self._wt.T.copy(),
                "pending": self._pending.copy(),
            },
            meta={
                "state_version": STATE_VERSION,
                "config": self.config.model_dump(mode="json"),
                "dim": self.dim,
                "initialised": self.initialised,
                "steps": self._t,
                "rng_state": json.dumps(self._rng.bit_generator.state),
            },
        )

    @classmethod
    def load(cls, path: str | Path) -> SelfOrganizingMap:
        """Read a map written by :meth:`save`; anything inconsistent raises SoptaError."""
        arrays, meta = sopta.load_state(path, kind="feature_learner", name="som")
        where = f"{path}: som state"
        if meta.get("state_version") != STATE_VERSION:
            raise sopta.SoptaError(
                f"{where} has layout version {meta.get('state_version')!r}, "
                f"this sopta reads version {STATE_VERSION}"
            )
        try:
            config = SOMConfig.model_validate(meta.get("config"))
        except ValidationError as exc:
            raise sopta.SoptaError(f"{where} has an invalid config: {exc}") from None
        dim = meta.get("dim")
        steps = meta.get("steps")
        initialised = meta.get("initialised")
        if (
            not isinstance(dim, int)
            or isinstance(dim, bool)
            or dim < 1
            or not isinstance(steps, int)
            or isinstance(steps, bool)
            or steps < 0
        ):
            raise sopta.SoptaError(f"{where}: bad dim {dim!r} or steps {steps!r}")
        if not isinstance(initialised, bool):
            raise sopta.SoptaError(f"{where}: bad 'initialised' flag {initialised!r}")
        for key in ("prototypes", "pending"):
            if key not in arrays or arrays[key].dtype != np.float64:
                raise sopta.SoptaError(f"{where}: missing or non-float64 array {key!r}")
        prototypes, pending = arrays["prototypes"], arrays["pending"]
        if (
            prototypes.shape != (config.n_units, dim)
            or pending.ndim != 2
            or (pending.shape[1] != dim)
        ):
            raise sopta.SoptaError(
                f"{where} is inconsistent: prototypes {prototypes.shape}, pending "
                f"{pending.shape}, {config.rows}x{config.cols} lattice, dim {dim}"
            )
        if (initialised and len(pending) > 0) or (
            not initialised and (steps > 0 or len(pending) >= config.init_samples)
        ):
            raise sopta.SoptaError(
                f"{where} is inconsistent: initialised {initialised}, {len(pending)} buffered "
                f"samples, {steps} steps"
            )
        if not (np.all(np.isfinite(prototypes)) and np.all(np.isfinite(pending))):
            raise sopta.SoptaError(f"{where} has non-finite values")
        learner = cls(config, dim)
        try:
            rng_state = meta["rng_state"]
            if not isinstance(rng_state, str) or len(rng_state) > 4096:
                raise ValueError("expected a short JSON string")
            learner._rng.bit_generator.state = json.loads(rng_state)
        except (KeyError, TypeError, ValueError, RecursionError) as exc:
            raise sopta.SoptaError(
                f"{where}: field 'rng_state': bad random-generator state ({exc})"
            ) from None
        learner._wt[:] = prototypes.T
        learner._n = config.n_units if initialised else 0
        learner._t = steps
        learner._pending = pending.copy()
        return learner

    # -- checks ----------------------------------------------------------------------------
    def _ready(self) -> None:
        if not self.initialised:
            raise sopta.SoptaError(
                f"som: the map is not initialised yet: it has {len(self._pending)} of the "
                f"{self.config.init_samples} samples init_samples asks for (train longer, lower "
                "init_samples, or call initialize)"
            )

    def _check_input(self, x: Any) -> FloatArray:
        return sopta.checked_input(x, self.dim, "som")

    def _check_samples(self, samples: Any) -> FloatArray:
        return sopta.checked_samples(samples, self.dim, "som")
