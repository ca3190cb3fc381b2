"""The Growing Neural Gas feature learner (Fritzke 1995); the algorithm is in ``_kernels``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

import sopta
from sopta import FloatArray, IntArray

from . import _kernels as kernels
from ._config import GNGConfig

__all__ = ["GrowingNeuralGas"]

#: version of the saved-state layout below (bump on incompatible changes)
STATE_VERSION = 1
_FLOAT64 = np.dtype(np.float64)
#: most memory a loaded network may allocate: a file with no units states its ``dim`` without
#: storing a single prototype of that size, so the size it implies is bounded here
_MAX_LOADED_BYTES = 1 << 30


class GrowingNeuralGas(sopta.FeatureLearner):
    """A Growing Neural Gas over ``dim``-dimensional sensations.

    Starts with no units; the first two samples become the first two units, and a unit is
    inserted every ``insertion_interval`` adaptation steps until ``max_nodes``. It never
    anneals, so ``partial_fit`` can continue at any time and a saved network continues exactly
    as if it had never stopped.

    Unit indices are the RL states: growth appends index ``n_units``; removing a unit (it lost
    its last edge) moves the last unit into its index, so at most one index changes then.

    Activation of unit i for input x: ``-||x - w_i||`` (maximum 0 exactly at the prototype).
    """

    def __init__(self, config: GNGConfig, dim: int) -> None:
        if dim < 1:
            raise sopta.SoptaError(f"gng: the input dimension must be >= 1, got {dim}")
        self.config = config
        self.dim = int(dim)
        m = config.max_nodes
        self._wt = np.zeros((self.dim, m))
        self._error = np.zeros(m)
        self._age = np.full((m, m), -1, dtype=np.int64)
        self._counters = np.zeros(2, dtype=np.int64)  # live units, adaptation steps
        self._n = 0  # live units as a Python int, for the winner fast path
        self._samples_seen = 0
        self._scratch = np.empty(m)
        self._numba = config.backend == "numba"
        self._prototypes_cache: FloatArray | None = None

    # -- sizes and state -------------------------------------------------------------------
    @property
    def n_units(self) -> int:
        return self._n

    @property
    def max_units(self) -> int:
        return self.config.max_nodes

    @property
    def prototypes(self) -> FloatArray:
        """Prototypes, shape (n_units, dim): a read-only snapshot."""
        if self._prototypes_cache is None:
            cache = np.ascontiguousarray(self._wt[:, : self.n_units].T)
            cache.flags.writeable = False
            self._prototypes_cache = cache
        return self._prototypes_cache

    @property
    def errors(self) -> FloatArray:
        """Accumulated (decayed) squared-distance error of each unit."""
        return self._error[: self.n_units].copy()

    @property
    def edges(self) -> IntArray:
        """Edges as rows (i, k) with i < k, shape (n_edges, 2)."""
        n = self.n_units
        i, k = np.nonzero(np.triu(self._age[:n, :n] >= 0, k=1))
        return np.stack([i, k], axis=1).astype(np.int64)

    @property
    def edge_ages(self) -> IntArray:
        """Age of each edge, in the order of :attr:`edges`."""
        edges = self.edges
        return self._age[edges[:, 0], edges[:, 1]].copy()

    def neighbours(self, unit: int) -> IntArray:
        """Units joined to ``unit`` by an edge."""
        self._check_unit(unit)
        return np.flatnonzero(self._age[unit, : self.n_units] >= 0).astype(np.int64)

    @property
    def adaptation_steps(self) -> int:
        """Adaptation steps done (samples after the first two)."""
        return int(self._counters[kernels.STEPS])

    @property
    def samples_seen(self) -> int:
        return self._samples_seen

    # -- training --------------------------------------------------------------------------
    def partial_fit(self, samples: FloatArray) -> None:
        """Train online on ``samples`` (n, dim), one at a time in order (any batch split gives
        the same network)."""
        data = self._check_samples(samples)
        if len(data) == 0:
            return
        c = self.config
        fit = kernels.fit_numba if self._numba else kernels.fit_numpy
        fit(
            self._wt,
            self._error,
            self._age,
            self._counters,
            data,
            c.eps_b,
            c.eps_n,
            c.max_edge_age,
            c.insertion_interval,
            c.alpha,
            c.d,
            c.max_nodes,
        )
        self._samples_seen += len(data)
        self._n = int(self._counters[kernels.N_UNITS])
        self._prototypes_cache = None

    # -- queries ---------------------------------------------------------------------------
    def winner(self, x: FloatArray) -> int:
        """Index of the unit nearest to ``x`` (lowest index on ties)."""
        if self._numba:
            # the agent calls this every primitive step: the common case costs three attribute
            # tests here, and the kernel checks the length and the unit count itself
            if type(x) is not np.ndarray or x.ndim != 1 or x.dtype is not _FLOAT64:
                x = self._check_input(x)
            best: int = kernels.winner_numba(self._wt, self._n, x, self._scratch)
            if best >= 0:
                return best
            if best == kernels.WRONG_LENGTH:
                self._check_input(x)
            if best == kernels.NO_UNITS:
                self._raise_empty()
        else:
            best = kernels.winner_numpy(self._wt, self._ready(1), self._check_input(x))
            if best >= 0:
                return best
        raise sopta.SoptaError("gng: the input contains NaN or infinite values")

    def two_winners(self, x: FloatArray) -> tuple[int, int]:
        """The nearest and the second-nearest unit to ``x``."""
        n = self._ready(2)
        x = self._check_input(x)
        if self._numba:
            s1, s2 = kernels.two_winners_numba(self._wt, n, x, self._scratch)
        else:
            s1, s2 = kernels.two_winners_numpy(self._wt, n, x)
        if s1 < 0:
            raise sopta.SoptaError("gng: the input contains NaN or infinite values")
        return int(s1), int(s2)

    def second_winner(self, x: FloatArray) -> int:
        """The second-nearest unit to ``x``."""
        return self.two_winners(x)[1]

    def winners(self, samples: FloatArray) -> IntArray:
        return self._winners(samples)[0]

    def activations(self, x: FloatArray) -> FloatArray:
        """``-||x - w_i||`` for every unit i."""
        n = self._ready(1)
        x = self._check_input(x)
        if self._numba:
            return kernels.activations_numba(self._wt, n, x)
        return kernels.activations_numpy(self._wt, n, x)

    def activation(self, x: FloatArray, unit: int) -> float:
        """``-||x - w_unit||`` (the same number as ``activations(x)[unit]``)."""
        self._check_unit(unit)
        return float(self.activations(x)[unit])

    def quantization_error(self, samples: FloatArray) -> float:
        """Mean distance from each sample to its winner's prototype."""
        _, min_d2 = self._winners(samples)
        return float(np.sqrt(min_d2).mean()) if len(min_d2) else 0.0

    def _winners(self, samples: FloatArray) -> tuple[IntArray, FloatArray]:
        n = self._ready(1)
        data = self._check_samples(samples)
        if self._numba:
            min_d2 = np.empty(len(data))
            return kernels.winners_numba(self._wt, n, data, min_d2), min_d2
        return kernels.winners_numpy(self._wt, n, data)

    def compiled(self) -> Any:
        """The compiled episode path's form (``sopta.compiled.CompiledFeatures``), or
        ``NotCompiled`` with the reason (``_compiled``)."""
        from ._compiled import compiled_features

        return compiled_features(self)

    # -- persistence -----------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write the network, its config and counters to ``path`` (safe npz, no pickle)."""
        n = self.n_units
        sopta.save_state(
            path,
            kind="feature_learner",
            name="gng",
            arrays={
                "prototypes": self._wt[:, :n].T.copy(),
                "errors": self._error[:n].copy(),
                "edge_ages": self._age[:n, :n].copy(),
            },
            meta={
                "state_version": STATE_VERSION,
                "config": self.config.model_dump(mode="json"),
                "dim": self.dim,
                "adaptation_steps": self.adaptation_steps,
                "samples_seen": self._samples_seen,
            },
        )

    @classmethod
    def load(cls, path: str | Path) -> GrowingNeuralGas:
        """Read a network written by :meth:`save`; anything inconsistent raises SoptaError."""
        arrays, meta = sopta.load_state(path, kind="feature_learner", name="gng")
        where = f"{path}: gng state"
        if not isinstance(meta.get("config"), dict):
            raise sopta.SoptaError(f"{where}: field 'config' must be an object")
        if meta.get("state_version") != STATE_VERSION:
            raise sopta.SoptaError(
                f"{where} has layout version {meta.get('state_version')!r}, "
                f"this sopta reads version {STATE_VERSION}"
            )
        try:
            config = GNGConfig.model_validate(meta.get("config"))
            dim = sopta.state_int(meta, "dim", where)
            steps = sopta.state_int(meta, "adaptation_steps", where)
            seen = sopta.state_int(meta, "samples_seen", where)
            prototypes = _array(arrays, "prototypes", np.float64, where)
            errors = _array(arrays, "errors", np.float64, where)
            ages = _array(arrays, "edge_ages", np.int64, where)
        except ValidationError as exc:
            raise sopta.SoptaError(f"{where} has an invalid config: {exc}") from None
        # the network allocates dim x max_nodes prototypes and max_nodes^2 edge ages
        implied = 8 * (dim * config.max_nodes + config.max_nodes**2 + 2 * config.max_nodes)
        if dim < 1 or implied > _MAX_LOADED_BYTES:
            raise sopta.SoptaError(
                f"{where}: field 'dim' = {dim} is not a usable input dimension (a network of "
                f"max_nodes {config.max_nodes} would need {implied} bytes; at most "
                f"{_MAX_LOADED_BYTES} are allowed)"
            )
        n = len(errors)
        if prototypes.shape != (n, dim) or ages.shape != (n, n) or n > config.max_nodes:
            raise sopta.SoptaError(
                f"{where} is inconsistent: prototypes {prototypes.shape}, errors {errors.shape}, "
                f"edge ages {ages.shape}, dim {dim}, max_nodes {config.max_nodes}"
            )
        if not (np.all(np.isfinite(prototypes)) and np.all(np.isfinite(errors))):
            raise sopta.SoptaError(f"{where} has non-finite prototypes or errors")
        # the first two samples make the first two units; every later one is a step
        if steps != max(seen - 2, 0) or (seen < 2 and n != seen):
            raise sopta.SoptaError(
                f"{where} is inconsistent: {seen} samples seen, {steps} steps, {n} units"
            )
        learner = cls(config, dim)
        learner._wt[:, :n] = prototypes.T
        learner._error[:n] = errors
        learner._age[:n, :n] = ages
        learner._counters[:] = (n, steps)
        learner._n = n
        learner._samples_seen = seen
        problem = learner.graph_problem()
        if problem is not None:
            raise sopta.SoptaError(f"{where} is not a valid network: {problem}")
        return learner

    def graph_problem(self) -> str | None:
        """Why the graph is not a valid GNG graph, or None when it is (used by load and tests):
        symmetric ages in 0..max_edge_age, no self-edges, every unit has an edge once n >= 2,
        no edge outside the live units."""
        n = self.n_units
        age = self._age
        if n > self.config.max_nodes:
            return f"{n} units exceed max_nodes {self.config.max_nodes}"
        if not np.array_equal(age, age.T):
            return "edge ages are not symmetric"
        if np.any(np.diagonal(age) != -1):
            return "a unit has an edge to itself"
        if np.any(age[n:, :] != -1) or np.any(age[:, n:] != -1):
            return "an edge touches a unit that does not exist"
        live = age[:n, :n]
        if np.any(live < -1) or np.any(live > self.config.max_edge_age):
            return f"an edge age is outside -1..{self.config.max_edge_age}"
        if n >= 2 and np.any(~np.any(live >= 0, axis=1)):
            return f"unit {int(np.flatnonzero(~np.any(live >= 0, axis=1))[0])} has no edge"
        return None

    # -- checks ----------------------------------------------------------------------------
    def _ready(self, at_least: int) -> int:
        n = self.n_units
        if n < at_least:
            if n == 0:
                self._raise_empty()
            raise sopta.SoptaError(f"gng: needs {at_least} units, has {n}; train it longer")
        return n

    def _raise_empty(self) -> None:
        raise sopta.SoptaError("gng: the network has no units yet; call partial_fit first")

    def _check_unit(self, unit: int) -> None:
        if not 0 <= unit < self.n_units:
            raise sopta.SoptaError(f"gng: unit {unit} out of range 0..{self.n_units - 1}")

    def _check_input(self, x: Any) -> FloatArray:
        return sopta.checked_input(x, self.dim, "gng")

    def _check_samples(self, samples: Any) -> FloatArray:
        return sopta.checked_samples(samples, self.dim, "gng")


def _array(arrays: dict[str, np.ndarray], key: str, dtype: type, where: str) -> np.ndarray:
    if key not in arrays:
        raise sopta.SoptaError(f"{where}: missing array {key!r}")
    value = arrays[key]
    if value.dtype != dtype:
        raise sopta.SoptaError(f"{where}: array {key!r} has dtype {value.dtype}, expected {dtype}")
    return value
