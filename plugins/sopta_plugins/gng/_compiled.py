"""The Growing Neural Gas's compiled form (``sopta.compiled.CompiledFeatures``): the winner,
one unit's activation and its prototype over the network's own arrays.

``fs = (wt, n_units, scratch)``: the transposed prototypes, the live units and the learner's
scratch buffer. ``winner`` is the kernel :meth:`GrowingNeuralGas.winner` calls
(``sopta.kernels.nearest_unit``) and ``activation`` computes the squared distances of every
unit as ``activations_numba`` does, so both paths give the same bits.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from sopta.compiled import CompiledFeatures, NotCompiled
from sopta.kernels import nearest_unit, squared_distances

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
    """``-||x - w_unit||``, the number ``GrowingNeuralGas.activation`` gives."""
    wt, n, scratch = fs
    squared_distances(wt, n, x, scratch)
    return -np.sqrt(scratch[unit])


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
