"""Gradient predictors for learned hill climbing: "learn to predict the gradients from
experience using standard supervised learning techniques" (the paper's Future Work).

A predictor answers, from the current sensation ``x`` alone, the question hill climbing asks the
simulator: how would the activation ``a_j(x) = -||x - w_j||`` of the climbed unit ``j`` change
under each primitive ``a``,

    g_a(x) = a_j(x_a) - a_j(x),

with ``x_a`` the sensation after ``a``. The activation is the feature learner's own: a learner
that measures distance in an encoding of the sensation (``FeatureLearner.encode`` and
``unit_codes``, e.g. the laplacian features) has ``a_j(x) = -||encode(x) - c_j||``, and the
targets and gains below are taken in that space. It learns from the exploration walk's primitive
transitions ``(x_t, a_t, x_t+1)``: every one is a sample of what ``a_t`` does from ``x_t``.

Two ridge-regression models (one linear map per primitive, closed form):

* ``predicts: sensation`` (default): a forward model of the sensation change,
  ``x_a - x ~= [x, 1] B_a``; the gradient is then computed exactly from the predicted
  sensation, ``g_a = ||x - w_j|| - ||x + [x, 1] B_a - w_j||``, for any unit (the model does not
  depend on the features, so a map that changes later is still served).
* ``predicts: activation``: the change of every unit's activation directly,
  ``a(x_a) - a(x) ~= [x, 1] M_a`` (one column per unit), read at column ``j``: the issue's
  "linear model per action on the activation differences".
* ``predicts: value``: hill climbing as reinforcement learning (the paper's alternative). For
  each unit ``j`` an optimal-stopping problem: reward ``r_j = a_j(x') - a_j(x)`` (the rise of
  its activation), actions the primitives or stopping (worth 0), discount ``gamma``. Linear
  ``Q_j(x, a) = [x, 1] M_a[:, j]`` by fitted Q iteration (Ernst et al., 2005) on the walk,
  ``Q <- ridge fit of r + gamma max(0, max_a' Q(x', a'))``, started from ``gamma = 0`` (the
  activation model) and iterated ``iterations`` times; the climb takes ``argmax_a Q_j`` while
  it is positive.

Ridge: ``B = (F'F + lambda I')^-1 F'Y`` with ``F = [x, 1]`` and ``I'`` the identity without the
bias entry; ``lambda = ridge * mean(diag(X'X))``, so ``ridge`` is free of the sensor's units.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from sopta import FeatureLearner, FloatArray, IntArray, PrimitiveTransitions, SoptaError

__all__ = [
    "RidgeGradientPredictor",
    "measures_in_the_sensation_space",
    "ridge_fit",
    "sensation_gains",
    "unit_distances",
]

PREDICTS = ("sensation", "activation", "value")


def _gram(inputs: FloatArray, ridge: float) -> FloatArray:
    """``F'F + lambda I'`` for ``F = [inputs, 1]`` (the bias is not penalised)."""
    n, dim = inputs.shape
    gram = np.empty((dim + 1, dim + 1))
    gram[:dim, :dim] = inputs.T @ inputs
    sums = inputs.sum(axis=0)
    gram[:dim, dim] = gram[dim, :dim] = sums
    gram[dim, dim] = n
    penalty = ridge * float(np.mean(np.diag(gram)[:dim])) if dim else 0.0
    gram[np.arange(dim), np.arange(dim)] += penalty
    return gram


def _solve(gram: FloatArray, inputs: FloatArray, targets: FloatArray) -> FloatArray:
    dim = inputs.shape[1]
    rhs = np.empty((dim + 1, targets.shape[1]))
    rhs[:dim] = inputs.T @ targets
    rhs[dim] = targets.sum(axis=0)
    try:
        solution = np.linalg.solve(gram, rhs)
    except np.linalg.LinAlgError:
        # singular only without a penalty (ridge 0 and too few distinct samples)
        solution = np.linalg.lstsq(gram, rhs, rcond=None)[0]
    return np.asarray(solution, dtype=np.float64)


def ridge_fit(inputs: FloatArray, targets: FloatArray, ridge: float) -> FloatArray:
    """Weights ``(dim + 1, k)`` of the ridge regression of ``targets`` (n, k) on
    ``[inputs, 1]`` (n, dim); the bias is not penalised."""
    return _solve(_gram(inputs, ridge), inputs, targets)


def _stop_or_go(weights: FloatArray, x: FloatArray) -> FloatArray:
    """``max(0, max_a Q(x, a))`` for every row of ``x`` and every unit: the value of the best
    of stopping and each primitive."""
    best = np.zeros((len(x), weights.shape[2]))
    for w in weights:
        np.maximum(best, x @ w[:-1] + w[-1], out=best)
    return best


def _distances(rows: FloatArray, prototype: FloatArray) -> FloatArray:
    diff = rows - prototype
    return np.sqrt(np.einsum("...j,...j->...", diff, diff))


def measures_in_the_sensation_space(features: FeatureLearner) -> bool:
    """Whether ``features`` measure distance in the sensation's own space (they keep
    ``FeatureLearner.encode`` and ``unit_codes``). The interface then fixes the activation to
    ``-||x - w_j||`` over the prototypes, and the conformance kit holds every learner's
    ``activation()`` to it, so the compiled kernel climbs exactly the learner's activation; a
    learner with its own encoding is climbed through ``activation()`` itself."""
    cls = type(features)
    return cls.encode is FeatureLearner.encode and cls.unit_codes is FeatureLearner.unit_codes


def unit_distances(features: FeatureLearner, rows: FloatArray) -> FloatArray:
    """``||encode(x) - c_i||`` for every row ``x`` of ``rows`` (n, dim) and every unit ``i``:
    minus the learner's activations, shape (n, n_units)."""
    codes = np.asarray(features.unit_codes, dtype=np.float64)
    encoded = np.asarray(features.encode(rows), dtype=np.float64)
    return _distances(encoded[:, None, :], codes)


def winner_distances(features: FeatureLearner, rows: FloatArray, units: IntArray) -> FloatArray:
    """``||encode(x_n) - c_units[n]||`` for every row: minus the activation of each row's own
    unit, shape (n,)."""
    codes = np.asarray(features.unit_codes, dtype=np.float64)
    encoded = np.asarray(features.encode(rows), dtype=np.float64)
    return _distances(encoded, codes[units])


def sensation_gains(
    x: FloatArray, matrix: FloatArray, bias: FloatArray, prototype: FloatArray
) -> FloatArray:
    """Numpy reference of the sensation model's gains: ``x_a = x + x M_a + b_a`` for every
    primitive (``matrix`` = [M_0 .. M_n-1] side by side, ``bias`` likewise), then
    ``g_a = ||x - w|| - ||x_a - w||``."""
    dim = len(x)
    predicted = (x @ matrix + bias).reshape(-1, dim) + x
    return float(np.sqrt((x - prototype) @ (x - prototype))) - _distances(predicted, prototype)


@njit(cache=True, fastmath=True)
def _sensation_gains_kernel(
    x: FloatArray,
    matrix: NDArray[np.float32],
    bias: FloatArray,
    prototype: FloatArray,
    scratch: NDArray[np.float32],
    out: FloatArray,
) -> None:
    """:func:`sensation_gains` in one pass into ``out``, with ``scratch`` (n_actions * dim).

    The predicted change ``x M_a`` is summed in float32 over a float32 copy of the matrix:
    half the memory traffic of float64 and twice the SIMD width, and no BLAS thread pool (one
    in every worker process would oversubscribe the cores). Its rounding (~1e-6 relative) is
    far below the model's own error (docs/learning.md); distances are in float64.
    """
    dim = x.shape[0]
    total = matrix.shape[1]
    for k in range(total):
        scratch[k] = 0.0
    for i in range(dim):
        xi = np.float32(x[i])
        row = matrix[i]
        for k in range(total):
            scratch[k] += xi * row[k]
    here = 0.0
    for j in range(dim):
        d = x[j] - prototype[j]
        here += d * d
    here = np.sqrt(here)
    for a in range(total // dim):
        s = 0.0
        base = a * dim
        for j in range(dim):
            d = x[j] + (scratch[base + j] + bias[base + j]) - prototype[j]
            s += d * d
        out[a] = here - np.sqrt(s)


class RidgeGradientPredictor:
    """One ridge regression per primitive, on the sensation (see the module docstring).

    ``gains(x, unit, prototypes)`` is the hot path (once per climbing move): for the sensation
    model a numba kernel (``accelerate``, default) or the numpy reference
    :func:`sensation_gains` (they agree to rounding); for the activation model only the climbed
    unit's column is computed (``n_actions`` dot products).
    """

    def __init__(
        self,
        predicts: str = "sensation",
        ridge: float = 1e-4,
        accelerate: bool = True,
        gamma: float = 0.9,
        iterations: int = 10,
    ) -> None:
        if predicts not in PREDICTS:
            raise ValueError(f"unknown predicts {predicts!r}; choose from {PREDICTS}")
        if not ridge >= 0.0:
            raise ValueError(f"ridge must be >= 0, got {ridge}")
        self.predicts = predicts
        self.ridge = float(ridge)
        self.accelerate = bool(accelerate)
        if not 0.0 <= gamma < 1.0 or iterations < 0:
            raise ValueError(f"need 0 <= gamma < 1 and iterations >= 0, got {gamma}, {iterations}")
        self.gamma = float(gamma)
        self.iterations = int(iterations)
        self.weights: FloatArray | None = None  # (n_actions, dim + 1, k)
        self.n_actions = 0
        self.dim = 0
        self.n_units = 0

    @property
    def fitted(self) -> bool:
        return self.weights is not None

    # -- learning ------------------------------------------------------------------------------
    def _targets(
        self, before: FloatArray, after: FloatArray, features: FeatureLearner
    ) -> FloatArray:
        if self.predicts == "sensation":
            return after - before
        # the rise of every unit's activation, in the learner's own space
        return unit_distances(features, before) - unit_distances(features, after)

    def fit(
        self,
        transitions: PrimitiveTransitions,
        features: FeatureLearner,
        n_actions: int,
        holdout: float,
    ) -> dict[str, Any]:
        """Fit on the first ``1 - holdout`` of the transitions (walk order) and report the error
        on the rest, which the model never saw; the deployed model is the one reported on."""
        n = len(transitions)
        if n == 0:
            raise SoptaError("learned_hill_climbing: no transitions to learn from")
        x, actions, x_next = (
            transitions.observations,
            transitions.actions,
            transitions.next_observations,
        )
        if x.shape[1] != features.dim:
            raise SoptaError(
                f"learned_hill_climbing: transitions have {x.shape[1]}-d sensations but the "
                f"features take {features.dim}-d inputs"
            )
        n_units = features.n_units
        n_train = n - round(holdout * n)
        if n_train < 1:
            raise SoptaError(f"learned_hill_climbing: holdout {holdout} leaves no training data")
        k = x.shape[1] if self.predicts == "sensation" else n_units
        weights = np.zeros((n_actions, x.shape[1] + 1, k))
        train = np.arange(n_train)
        counts = np.bincount(actions[train], minlength=n_actions)
        missing = [a for a in range(n_actions) if counts[a] == 0]
        if missing:
            raise SoptaError(
                f"learned_hill_climbing: the walk never took primitive(s) {missing} in its "
                f"first {n_train} transitions; nothing to learn them from"
            )
        by_action = [train[actions[train] == a] for a in range(n_actions)]
        grams = [_gram(x[rows], self.ridge) for rows in by_action]
        rewards = [self._targets(x[rows], x_next[rows], features) for rows in by_action]
        for a, rows in enumerate(by_action):
            weights[a] = _solve(grams[a], x[rows], rewards[a])
        if self.predicts == "value":
            for _ in range(self.iterations):
                weights = np.stack(
                    [
                        _solve(
                            grams[a],
                            x[rows],
                            rewards[a] + self.gamma * _stop_or_go(weights, x_next[rows]),
                        )
                        for a, rows in enumerate(by_action)
                    ]
                )
        self.weights = weights
        self.n_actions = n_actions
        self.dim = x.shape[1]
        self.n_units = n_units
        self._prepare()
        return {
            "predicts": self.predicts,
            "ridge": self.ridge,
            **(
                {"gamma": self.gamma, "iterations": self.iterations}
                if self.predicts == "value"
                else {}
            ),
            "transitions": n,
            "train": int(n_train),
            "heldout": int(n - n_train),
            "heldout_is": "the last transitions of the walk, never seen by the fit",
            **self._heldout_report(transitions, features, np.arange(n_train, n)),
        }

    def _heldout_report(
        self, transitions: PrimitiveTransitions, features: FeatureLearner, rows: IntArray
    ) -> dict[str, Any]:
        """Error of the predicted change of the winner's activation on held-out transitions."""
        if len(rows) == 0:
            return {"winner_gain_rmse": None}
        assert self.weights is not None
        x = transitions.observations[rows]
        x_next = transitions.next_observations[rows]
        actions = transitions.actions[rows]
        winners = features.winners(x)
        # the rise of the winner's activation, in the learner's own space
        here = winner_distances(features, x, winners)
        realized = here - winner_distances(features, x_next, winners)
        predicted = np.empty(len(rows))
        change_error = np.empty_like(x) if self.predicts == "sensation" else None
        for a in range(self.n_actions):
            mine = np.flatnonzero(actions == a)
            if len(mine) == 0:
                continue
            out = x[mine] @ self.weights[a, :-1] + self.weights[a, -1]
            if change_error is not None:
                change_error[mine] = out - (x_next[mine] - x[mine])
                predicted[mine] = here[mine] - winner_distances(
                    features, x[mine] + out, winners[mine]
                )
            else:
                predicted[mine] = out[np.arange(len(mine)), winners[mine]]
        error = predicted - realized
        if self.predicts == "value":
            # a Q value is a discounted sum of rises, not one rise: compare it with its target
            bootstrap = _stop_or_go(self.weights, x_next)[np.arange(len(rows)), winners]
            bellman = predicted - (realized + self.gamma * bootstrap)
            return {
                "bellman_rmse": float(np.sqrt(np.mean(bellman**2))),
                "winner_gain_std": float(np.std(realized)),
                "winner_gain_sign_agreement": float(
                    np.mean(np.sign(predicted) == np.sign(realized))
                ),
            }
        report: dict[str, Any] = {
            # the quantity hill climbing acts on: the climbed unit's activation change
            "winner_gain_rmse": float(np.sqrt(np.mean(error**2))),
            "winner_gain_mae": float(np.mean(np.abs(error))),
            "winner_gain_std": float(np.std(realized)),
            "winner_gain_r2": float(1.0 - np.mean(error**2) / max(float(np.var(realized)), 1e-300)),
            "winner_gain_sign_agreement": float(np.mean(np.sign(predicted) == np.sign(realized))),
        }
        if change_error is not None:
            report["sensation_change_rmse"] = float(np.sqrt(np.mean(change_error**2)))
            report["sensation_change_rms"] = float(np.sqrt(np.mean((x_next - x) ** 2)))
        return report

    # -- predicting ---------------------------------------------------------------------------
    def _prepare(self) -> None:
        """Lay the per-primitive maps out for the hot path."""
        assert self.weights is not None
        n_actions, rows, k = self.weights.shape
        # sensation model: (dim, n_actions * dim), the maps side by side, and the biases
        self._matrix = np.ascontiguousarray(self.weights[:, :-1, :].transpose(1, 0, 2)).reshape(
            rows - 1, n_actions * k
        )
        self._bias = self.weights[:, -1, :].reshape(n_actions * k).copy()
        # activation model: one (n_actions, dim + 1) block per unit, contiguous
        self._by_unit = np.ascontiguousarray(self.weights.transpose(2, 0, 1))
        self._matrix32 = self._matrix.astype(np.float32)
        self._scratch = np.empty(n_actions * k, dtype=np.float32)
        self._x1 = np.ones(rows)

    def _fitted(self) -> None:
        if self.weights is None:
            raise SoptaError(
                "learned_hill_climbing: the predictor is not fitted (it learns from the "
                "exploration walk: run it through `sopta run`, or call fit)"
            )

    def predicted_sensations(self, x: FloatArray) -> FloatArray:
        """The sensation model's ``x_a = x + [x, 1] B_a`` for every primitive, shape
        (n_actions, dim) (a fresh array)."""
        self._fitted()
        if self.predicts != "sensation":
            raise SoptaError(
                f"learned_hill_climbing: a model that predicts {self.predicts!r} predicts no "
                "sensations"
            )
        return np.asarray((x @ self._matrix + self._bias).reshape(-1, len(x)) + x)

    def gains_of(self, features: FeatureLearner, x: FloatArray, unit: int) -> FloatArray:
        """Predicted ``g_a`` of unit ``unit`` for every primitive, measured by the learner's
        own ``activation()`` (a fresh array): for the sensation model
        ``activation(x_a, j) - activation(x, j)`` over the predicted sensations; the activation
        and value models were fitted on the learner's own activations already."""
        if self.predicts != "sensation":
            return self.gains(x, unit, features.prototypes)
        here = features.activation(x, unit)
        return np.array(
            [features.activation(row, unit) - here for row in self.predicted_sensations(x)]
        )

    def gains(self, x: FloatArray, unit: int, prototypes: FloatArray) -> FloatArray:
        """Predicted ``g_a`` of unit ``unit`` for every primitive, from sensation ``x``
        (a fresh array), with the sensation model's gains measured to ``prototypes[unit]`` in
        the sensation's space (the hot path for learners that measure distance there;
        :meth:`gains_of` for the others)."""
        self._fitted()
        if self.predicts != "sensation":
            if unit >= self.n_units:
                raise SoptaError(
                    f"learned_hill_climbing: unit {unit} did not exist when the activation "
                    f"model was fitted ({self.n_units} units); use predicts: sensation with "
                    "features that change during the task"
                )
            x1 = self._x1
            x1[:-1] = x
            return np.asarray(self._by_unit[unit] @ x1)
        if not self.accelerate:
            return sensation_gains(x, self._matrix, self._bias, prototypes[unit])
        out = np.empty(self.n_actions)
        _sensation_gains_kernel(x, self._matrix32, self._bias, prototypes[unit], self._scratch, out)
        return out

    # -- persistence --------------------------------------------------------------------------
    def arrays(self) -> dict[str, np.ndarray]:
        if self.weights is None:
            raise SoptaError("learned_hill_climbing: nothing to save, the predictor is not fitted")
        return {"weights": self.weights}

    def meta(self) -> dict[str, Any]:
        return {
            "predicts": self.predicts,
            "ridge": self.ridge,
            "gamma": self.gamma,
            "iterations": self.iterations,
            "n_units": self.n_units,
        }

    def restore(self, arrays: dict[str, np.ndarray], meta: dict[str, Any], where: str) -> None:
        weights = arrays.get("weights")
        if weights is None or weights.ndim != 3:
            raise SoptaError(f"{where}: no (n_actions, dim + 1, k) weights")
        if meta.get("predicts") != self.predicts:
            raise SoptaError(
                f"{where}: holds a model that predicts {meta.get('predicts')!r}, this law's "
                f"config says {self.predicts!r}"
            )
        if not np.all(np.isfinite(weights)):
            raise SoptaError(f"{where}: the weights are not finite")
        n_actions, rows, k = weights.shape
        n_units = int(meta.get("n_units", 0))
        if self.predicts == "sensation" and k != rows - 1:
            raise SoptaError(f"{where}: a sensation model maps dim -> dim, got {rows - 1} -> {k}")
        if self.predicts != "sensation" and k != n_units:
            raise SoptaError(f"{where}: {k} outputs for {n_units} units")
        self.weights = np.array(weights, dtype=np.float64)
        self.n_actions, self.dim, self.n_units = n_actions, rows - 1, n_units
        self._prepare()
