"""The records plugins hand to the registry: small, typed and frozen."""

from __future__ import annotations

import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Strict

__all__ = ["BenchRecord", "BenchmarkSpec", "ComponentConfig", "ComponentSpec", "ConfigModel"]


class ConfigModel(BaseModel):
    """Base of every config model: the sections of an experiment file and what they nest.

    - unknown keys are refused and instances are frozen;
    - every float field refuses NaN and infinity (a NaN heading gives NaN returns, an
      infinite radius ends every episode at once); a field that means to accept them says so
      with ``Field(allow_inf_nan=True)``;
    - scalars are strict: an integer field takes only integers (``runs: true`` or
      ``runs: "3"`` is refused, not read as 1 or 3), a float field only numbers, a boolean
      field only ``true``/``false``.

    Nested sections of a component (a start pose, a sensor) subclass this too, so that the
    rules hold at every depth.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs: Any) -> None:
        super().__pydantic_init_subclass__(**kwargs)
        # pydantic's lax mode reads true as 1 and "3" as 3: make scalar fields strict
        changed = False
        for info in cls.__pydantic_fields__.values():
            if _is_scalar(info.annotation) and not any(
                isinstance(m, Strict) for m in info.metadata
            ):
                info.metadata.append(Strict())
                changed = True
        if changed:
            cls.model_rebuild(force=True)


def _members(annotation: Any) -> tuple[Any, ...]:
    """The alternatives of a union (``int | None`` -> int, None), Annotated unwrapped."""
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _members(typing.get_args(annotation)[0])
    if origin is typing.Union or origin is types.UnionType:
        return tuple(m for arg in typing.get_args(annotation) for m in _members(arg))
    return (annotation,)


def _is_scalar(annotation: Any) -> bool:
    """int, float or bool, optionally ``| None`` (strict mode would refuse a list for a tuple
    field, so containers keep pydantic's default)."""
    members = {m for m in _members(annotation) if m is not type(None)}
    return bool(members) and (members <= {int, float} or members == {bool})


class ComponentConfig(ConfigModel):
    """Base of every component's config section.

    Subclasses declare ``type: Literal["<name>"] = "<name>"`` and their parameters with
    defaults and descriptions (``Field(description=...)``); unknown keys are refused, float
    fields refuse NaN and infinity, and numbers are strict (see :class:`ConfigModel`).
    """

    def input_files(self, config_dir: Path) -> list[Path]:
        """Files this section makes the component read (a map file, say), resolved against
        ``config_dir``. Their content is part of the experiment's identity: a results
        directory refuses to resume when one of them changed. Default: none."""
        return []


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
        default_order: control laws only: this law's place in the laws of an options section
            that names none (``actions: {type: options}``), with its default config; the laws
            that set it, in this order, are the default high-level action (the paper's are
            trajectory following, 0, then hill climbing, 1). None: not a default law.
        short_name: control laws only: the law's label in option names (``tf`` gives
            ``tf-ahead-then-...``); None: its name.
    """

    name: str
    factory: Callable[..., Any]
    config_model: type[ComponentConfig]
    description: str
    load: Callable[[Any], Any] | None = None
    default_order: int | None = None
    short_name: str | None = None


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
