"""A feature learner that keeps what it is fed, for checks of explorers."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..._base.errors import SoptaError
from ..._base.inputs import checked_samples
from ..._runtime.interfaces import FeatureLearner, FloatArray

__all__ = ["RecordingFeatureLearner"]


class RecordingFeatureLearner(FeatureLearner):
    """Keeps every batch ``partial_fit`` receives, in order; it learns nothing."""

    def __init__(self, dim: int) -> None:
        self.dim = dim
        self.batches: list[FloatArray] = []

    @property
    def samples_seen(self) -> int:
        return sum(len(b) for b in self.batches)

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
        self.batches.append(checked_samples(samples, self.dim, "recording feature learner").copy())

    def winner(self, x: FloatArray) -> int:
        raise SoptaError("the recording feature learner has no units")

    def save(self, path: str | Path) -> None:
        raise SoptaError("the recording feature learner cannot be saved")

    @classmethod
    def load(cls, path: str | Path) -> RecordingFeatureLearner:
        raise SoptaError("the recording feature learner cannot be loaded")
