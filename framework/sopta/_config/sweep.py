"""Ablations as grids: ``sweep:`` maps dotted keys under ``agent`` to lists of values, and the
experiment's conditions become every combination, each named so that a user can read and type
it.

``sweep: {agent.feature_learner.type: [gng, som], agent.feature_learner.max_nodes: [20, 40]}``
gives the grid points ``gng_max_nodes-20``, ``gng_max_nodes-40``, ``som_max_nodes-20``, ... A
point's name joins one piece per key with ``_``: a ``type`` key gives its value alone (the
value names a component), any other key ``label-value``, with the key's last segment as its
label (more segments, joined by ``_``, where two keys share one). Numbers are written so that a
name stays a name: ``0.05`` is ``0p05``, ``-1`` is ``m1``; a value that is no plain word (a
mapping, a list) is named by its place in the key's list (``laws-0``).

This module parses and names the grid; :func:`sopta._config.models.resolve` merges each point
over the conditions, validates it like any condition and drops the keys that do not apply.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .._base.errors import ConfigError
from .safe_yaml import SourceMap

__all__ = ["MAX_GRID_CONDITIONS", "GridPoint", "SweepKey", "grid_points", "parse_sweep"]

#: the most conditions a sweep may make (grid points x conditions): each is ``runs`` task runs
MAX_GRID_CONDITIONS = 256

_WORD = re.compile(r"[A-Za-z0-9_-]+")


@dataclass(frozen=True)
class SweepKey:
    """One axis of the grid: a dotted key under ``agent``, its values, and where they were
    written."""

    key: str
    values: tuple[Any, ...]
    label: str
    where: str
    value_where: tuple[str, ...]

    @property
    def path(self) -> tuple[str, ...]:
        return tuple(self.key.split("."))

    def piece(self, index: int) -> str:
        """This key's part of a grid point's name, for its value number ``index``."""
        value = _value_word(self.values[index], index)
        return value if self.path[-1] == "type" else f"{self.label}-{value}"


@dataclass(frozen=True)
class GridPoint:
    """One combination: the index of each key's value (in the order the keys were written)."""

    choice: tuple[int, ...]

    def values(self, keys: tuple[SweepKey, ...], applied: frozenset[str]) -> dict[str, Any]:
        """The dotted key -> value overrides of this point, for the keys that apply to it."""
        return {
            k.key: k.values[i] for k, i in zip(keys, self.choice, strict=True) if k.key in applied
        }

    def name(self, keys: tuple[SweepKey, ...], applied: frozenset[str]) -> str:
        pieces = [k.piece(i) for k, i in zip(keys, self.choice, strict=True) if k.key in applied]
        return "_".join(pieces) or "none"


def _value_word(value: Any, index: int) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if value is None:
        return "null"
    if isinstance(value, int):
        return str(value).replace("-", "m")
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(index)
        return repr(value).replace("-", "m").replace(".", "p").replace("+", "")
    if isinstance(value, str) and _WORD.fullmatch(value):
        return value
    if isinstance(value, Mapping) and isinstance(value.get("type"), str):
        if _WORD.fullmatch(value["type"]):
            return f"{value['type']}{index}"
    return str(index)


def _labels(keys: list[str]) -> dict[str, str]:
    """The shortest suffix of each key's segments (joined by ``_``) that no other key of the
    sweep shares; ``type`` keys are named by their values and need none."""
    labels: dict[str, str] = {}
    for key in keys:
        parts = key.split(".")
        for n in range(1, len(parts) + 1):
            label = "_".join(parts[-n:])
            others = ["_".join(o.split(".")[-n:]) for o in keys if o != key]
            if label not in others:
                break
        labels[key] = label
    return labels


def parse_sweep(raw: Any, sources: SourceMap, origin: str) -> tuple[SweepKey, ...]:
    """The sweep's keys, checked: a non-empty mapping of dotted keys under ``agent`` to
    non-empty lists of distinct values."""
    where = sources.get(("sweep",), origin)
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{where}: sweep: expected a mapping of dotted keys to lists of values")
    if not raw:
        raise ConfigError(
            f"{where}: sweep: empty (no key to vary); leave it out, or give 'agent.KEY: [values]'"
        )
    labels = _labels([str(k) for k in raw])
    keys = []
    for key, values in raw.items():
        key_where = sources.get(("sweep", key), where)
        if not isinstance(key, str) or not key.startswith("agent.") or "" in key.split("."):
            raise ConfigError(
                f"{key_where}: sweep: key {key!r} must be a dotted key under 'agent' (like a "
                "condition's overrides), e.g. agent.feature_learner.max_nodes"
            )
        if not isinstance(values, list):
            raise ConfigError(
                f"{key_where}: sweep.{key}: expected a list of values, got {values!r} (one "
                "value belongs in the base agent)"
            )
        if not values:
            raise ConfigError(f"{key_where}: sweep.{key}: an empty list gives no grid point")
        for i, value in enumerate(values):
            if value in values[:i]:
                raise ConfigError(
                    f"{sources.get(('sweep', key, i), key_where)}: sweep.{key}: {value!r} is "
                    "listed twice"
                )
        value_where = tuple(sources.get(("sweep", key, i), key_where) for i in range(len(values)))
        keys.append(SweepKey(key, tuple(values), labels[key], key_where, value_where))
    return tuple(keys)


def grid_points(keys: tuple[SweepKey, ...], conditions: int, where: str) -> list[GridPoint]:
    """Every combination of the keys' values, refusing more than :data:`MAX_GRID_CONDITIONS`
    conditions in all (``conditions`` base conditions, each crossed with the grid)."""
    sizes = [len(k.values) for k in keys]
    points = math.prod(sizes)
    if points * conditions > MAX_GRID_CONDITIONS:
        shape = " x ".join(str(n) for n in sizes)
        crossed = f" x {conditions} conditions" if conditions > 1 else ""
        raise ConfigError(
            f"{where}: sweep: {shape} = {points} grid points{crossed} = "
            f"{points * conditions} conditions, more than {MAX_GRID_CONDITIONS} (each is "
            "`runs` task runs); split the sweep into several experiments"
        )
    return [GridPoint(choice) for choice in itertools.product(*(range(n) for n in sizes))]
