"""The records plugins hand to the registry: small, typed and frozen."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ConfigDict

__all__ = ["BenchRecord", "BenchmarkSpec", "ComponentConfig", "ComponentSpec"]


class ComponentConfig(BaseModel):
    """Base of every component's config section.

    Subclasses declare ``type: Literal["<name>"] = "<name>"`` and their parameters with
    defaults and descriptions (``Field(description=...)``); unknown keys are refused.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)


@dataclass(frozen=True, slots=True)
class ComponentSpec:
    """One component a plugin provides.

    Attributes:
        name: the ``type:`` users write in YAML (lowercase, ``[a-z][a-z0-9_]*``).
        factory: ``factory(config, context) -> component``; ``config`` is an instance of
            ``config_model`` and ``context`` a :class:`sopta.BuildContext`.
        config_model: the pydantic model of the component's config section; its ``type`` field
            must be ``Literal[name]``.
        description: one line shown by ``sopta plugins``.
        load: optional ``load(path) -> component`` that restores a component of this type
            saved with its ``save`` method (feature learners provide it, so that
            ``sopta plot features FILE`` can open any saved feature set).
    """

    name: str
    factory: Callable[..., Any]
    config_model: type[ComponentConfig]
    description: str
    load: Callable[[Any], Any] | None = None


@dataclass(frozen=True, slots=True)
class BenchRecord:
    """One line of a benchmark table; ``ratio = value / baseline_value`` where both exist.

    Attributes:
        name, value, unit: what was measured (a median over repeats for a throughput).
        baseline, baseline_value: what it is compared with, measured in the same run.
        ratio: ``value / baseline_value``.
        spread: (slowest, fastest) sample of ``value`` over ``repeats`` repeats, when measured
            with :func:`sopta.bench.measure`; ``baseline_spread`` the same for the baseline.
    """

    name: str
    value: float
    unit: str
    baseline: str | None = None
    baseline_value: float | None = None
    ratio: float | None = None
    spread: tuple[float, float] | None = None
    baseline_spread: tuple[float, float] | None = None
    repeats: int | None = None

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "value": self.value,
            "unit": self.unit,
            "baseline": self.baseline,
            "baseline_value": self.baseline_value,
            "ratio": self.ratio,
            "spread": list(self.spread) if self.spread is not None else None,
            "baseline_spread": (
                list(self.baseline_spread) if self.baseline_spread is not None else None
            ),
            "repeats": self.repeats,
        }


@dataclass(frozen=True, slots=True)
class BenchmarkSpec:
    """A benchmark ``sopta bench NAME`` runs.

    Attributes:
        name: the subcommand name (``sim``, ``features``, ``agent``, ...).
        run: ``run(quick: bool) -> list[BenchRecord]``; ``quick`` asks for a short smoke run.
        description: one line for ``sopta bench --help``.
    """

    name: str
    run: Callable[[bool], list[BenchRecord]]
    description: str
