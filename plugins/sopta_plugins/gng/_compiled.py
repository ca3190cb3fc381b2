"""The Growing Neural Gas's compiled form (``sopta.compiled.CompiledFeatures``): the winner,
one unit's activation and its prototype over the network's own arrays.

``fs = (wt, n_units, scratch)``: the transposed prototypes, the live units and the learner's
scratch buffer. ``winner`` is the kernel :meth:`GrowingNeuralGas.winner` calls
(``sopta.kernels.nearest_unit``) and ``activation`` sums one unit's squares in the order
``activations_numba`` sums them, so both paths give the same bits.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from sopta.compiled import CompiledFeatures, NotCompiled
from sopta.kernels import nearest_unit

if TYPE_CHECKING:
    from ._learner import GrowingNeuralGas

__all__ = ["activation", "compiled_features", "prototype", "winner"]


@njit(cache=True)
def winner(fs, x):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The unit nearest to ``x`` (a negative ``sopta.kernels`` code when it cannot answer)."""
    wt, n, scratch = fs
    return nearest_unit(wt, n, x, scratch)


@njit(cache=True)
def activation(fs, x, unit):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``-||x - w_unit||``, the number ``GrowingNeuralGas.activation`` gives.

    ``squared_distances`` (what the Python form computes, for every unit) adds each unit's
    squares in input order from 0.0, eight inputs per pass but one after the other, so the
    sum of one unit's squares in that order is the same number at 1/n_units of the work."""
    wt = fs[0]
    total = 0.0
    for j in range(wt.shape[0]):
        d = wt[j, unit] - x[j]
        total += d * d
    return -np.sqrt(total)


@njit(cache=True)
def prototype(fs, unit, out):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The prototype of ``unit`` into ``out``."""
    wt = fs[0]
    for j in range(wt.shape[0]):
        out[j] = wt[j, unit]


def compiled_features(gng: GrowingNeuralGas) -> CompiledFeatures | NotCompiled:
    """The compiled form, or why there is none (the numpy backend is the reference)."""
    if not gng._numba:
        return NotCompiled("backend: numpy asks for the numpy reference")

    def state() -> tuple[Any, ...]:
        return (gng._wt, gng._n, gng._scratch)

    return CompiledFeatures(winner=winner, activation=activation, prototype=prototype, state=state)
