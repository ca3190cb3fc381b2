"""The ``gng`` config section: Fritzke's (1995) parameters, with his values as defaults."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

import sopta

__all__ = ["GNGConfig"]


class GNGConfig(sopta.ComponentConfig):
    """Growing Neural Gas (Fritzke 1995). The defaults are the paper's; the sopta paper
    reproduction uses eps_b 0.05, eps_n 0.0006, insertion_interval 200, max_edge_age 100,
    max_nodes 40 (see docs/features.md)."""

    type: Literal["gng"] = "gng"
    eps_b: float = Field(
        0.2, gt=0.0, le=1.0, description="learning rate of the winner (Fritzke's epsilon_b)"
    )
    eps_n: float = Field(
        0.006,
        ge=0.0,
        le=1.0,
        description="learning rate of the winner's topological neighbours (epsilon_n)",
    )
    max_edge_age: int = Field(
        50, ge=1, description="edges older than this are removed (Fritzke's a_max)"
    )
    insertion_interval: int = Field(
        100,
        ge=1,
        description="a unit is inserted every this many adaptation steps (Fritzke's lambda)",
    )
    alpha: float = Field(
        0.5,
        gt=0.0,
        le=1.0,
        description="factor applied to the errors of the two units a new unit is inserted between",
    )
    d: float = Field(
        0.995, gt=0.0, le=1.0, description="factor applied to every unit's error after each step"
    )
    max_nodes: int = Field(
        100,
        ge=2,
        le=2000,
        description="most units the network grows to (the RL state table's size)",
    )
    backend: Literal["numba", "numpy"] = Field(
        "numba",
        description="numba (fast) or numpy (reference); both give identical results",
    )
