"""The ``som`` config section: lattice, annealing schedule and initialisation."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

import sopta

__all__ = ["SOMConfig"]


class SOMConfig(sopta.ComponentConfig):
    """Kohonen self-organizing map with a gaussian neighbourhood.

    The learning rate and the neighbourhood radius go from their ``_start`` to their ``_end``
    value over ``total_steps`` samples (linearly or exponentially) and stay at the end value
    afterwards; the step count is part of the saved state, so training resumes mid-schedule.
    """

    type: Literal["som"] = "som"
    rows: int = Field(10, ge=1, le=200, description="lattice rows")
    cols: int = Field(10, ge=1, le=200, description="lattice columns")
    topology: Literal["rectangular", "hexagonal"] = Field(
        "rectangular",
        description="lattice: rectangular grid, or hexagonal (odd rows shifted by half a unit)",
    )
    learning_rate_start: float = Field(
        0.5, gt=0.0, le=1.0, description="learning rate at the first sample"
    )
    learning_rate_end: float = Field(
        0.01, gt=0.0, le=1.0, description="learning rate from total_steps on"
    )
    sigma_start: float | None = Field(
        None,
        gt=0.0,
        description="neighbourhood radius (lattice units) at the first sample; "
        "null = max(rows, cols) / 2",
    )
    sigma_end: float = Field(0.5, gt=0.0, description="neighbourhood radius from total_steps on")
    decay: Literal["linear", "exponential"] = Field(
        "exponential",
        description="schedule shape: v(t) = v0 + (v1 - v0) f or v0 (v1 / v0)^f, f = min(t, T) / T",
    )
    total_steps: int = Field(
        50_000,
        ge=1,
        description="samples over which learning rate and radius are annealed (T)",
    )
    init: Literal["samples", "pca"] = Field(
        "pca",
        description="initial prototypes: random distinct samples, or a grid spanning the first "
        "two principal components",
    )
    init_samples: int = Field(
        500,
        ge=1,
        le=1_000_000,  # buffered in memory
        description="the first this many samples are buffered to initialise the map from, then "
        "trained on in order (so batch boundaries never change the result)",
    )
    backend: Literal["numba", "numpy"] = Field(
        "numba",
        description="numba (fast) or numpy (reference); both give the same winners",
    )

    @model_validator(mode="after")
    def _check(self) -> SOMConfig:
        if self.rows * self.cols < 2:
            raise ValueError("the lattice needs at least 2 units (rows * cols >= 2)")
        if self.learning_rate_end > self.learning_rate_start:
            raise ValueError("learning_rate_end must not exceed learning_rate_start")
        if self.sigma_end > self.initial_sigma:
            raise ValueError(
                f"sigma_end ({self.sigma_end}) must not exceed sigma_start ({self.initial_sigma})"
            )
        if self.init == "pca" and self.init_samples < 2:
            raise ValueError("init 'pca' needs init_samples >= 2")
        return self

    @property
    def initial_sigma(self) -> float:
        """``sigma_start``, or half the longer side of the lattice when it is null."""
        if self.sigma_start is not None:
            return self.sigma_start
        return max(self.rows, self.cols) / 2.0

    @property
    def n_units(self) -> int:
        return self.rows * self.cols
