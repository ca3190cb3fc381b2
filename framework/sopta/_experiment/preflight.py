"""Checks before any work starts: build what is cheap, and fingerprint the input files.

``sopta validate`` and ``sopta run`` both call :func:`check_experiment`: it builds each
condition's world (which loads and checks its map: polygons, start, goal), its explorer, its
feature learner and its control laws, so that a value only a component can judge (a start pose
inside a wall, a self-intersecting boundary in a map file) is reported as

    config-file:line: agent.world.start: detail

before a results directory is touched, instead of as a traceback from a worker. The learner and
the causal map are built too, at the largest size the features can reach (the feature
learner's ``max_units`` states and features; the run builds them again at the learned size),
so that a setting only they can judge (``qnet``'s ``device: cuda`` on a machine without CUDA)
is refused by ``sopta validate``, not after exploration.

:func:`input_digests` hashes every file a config refers to (``ComponentConfig.input_files``):
the digests are part of the experiment's identity, so a results directory refuses to resume
after one of them changed.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from .._base.errors import ConfigError, ConfigFieldError, SoptaError
from .._config.models import ResolvedExperiment
from .._config.records import ComponentConfig
from .._config.registry import Registry
from .._config.safe_yaml import SourceMap
from .._runtime.interfaces import BuildContext, World
from .assembly import build_options
from .store import file_sha256

__all__ = ["check_experiment", "input_digests", "verify_input_digests"]


def _components(model: Any, path: tuple[str | int, ...]) -> list[tuple[tuple, ComponentConfig]]:
    """Every component section inside a config model, with its dotted path."""
    found: list[tuple[tuple, ComponentConfig]] = []
    if isinstance(model, ComponentConfig):
        found.append((path, model))
    if isinstance(model, BaseModel):
        for name in type(model).model_fields:
            found.extend(_components(getattr(model, name), (*path, name)))
    elif isinstance(model, (list, tuple)):
        for index, item in enumerate(model):
            found.extend(_components(item, (*path, index)))
    return found


def _dotted(path: tuple[str | int, ...]) -> str:
    return ".".join(str(p) for p in path)


def _where(sources: SourceMap, path: tuple[str | int, ...], fallback: str) -> str:
    """The file:line of the deepest key of ``path`` that the sources know."""
    for n in range(len(path), -1, -1):
        if tuple(path[:n]) in sources:
            return sources[tuple(path[:n])]
    return fallback


def _input_files(experiment: ResolvedExperiment) -> list[tuple[str, Path]]:
    """(dotted config path, file) of every file the experiment's components read."""
    config_dir = experiment.config_dir
    seen: dict[Path, str] = {}
    sections = [(("runner",), experiment.config.runner)]
    for agent in experiment.conditions.values():
        sections.extend(_components(agent, ("agent",)))
    for path, section in sections:
        if not isinstance(section, ComponentConfig):
            continue
        for file in section.input_files(config_dir):
            seen.setdefault(Path(os.path.abspath(file)), _dotted(path))
    return [(where, file) for file, where in seen.items()]


def _key(file: Path, config_dir: Path) -> str:
    try:
        return str(file.relative_to(Path(os.path.abspath(config_dir))))
    except ValueError:
        return str(file)


def input_digests(experiment: ResolvedExperiment) -> dict[str, dict[str, str]]:
    """``{file: {"sha256": ..., "field": dotted config path, "path": absolute}}`` of every
    input file; relative names (against the config's directory) where possible, so that a
    results directory can move with its config."""
    digests: dict[str, dict[str, str]] = {}
    for where, file in _input_files(experiment):
        try:
            sha = file_sha256(file)
        except OSError as exc:
            raise SoptaError(f"{file}: cannot read input file named in {where}: {exc}") from None
        digests[_key(file, experiment.config_dir)] = {
            "sha256": sha,
            "field": where,
            "path": str(file),
        }
    return digests


def verify_input_digests(digests: dict[str, dict[str, str]], when: str) -> None:
    """Refuse when an input file no longer has the digest recorded in ``digests``."""
    for name, entry in digests.items():
        path = Path(entry["path"])
        try:
            sha = file_sha256(path)
        except OSError:
            sha = "missing"
        if sha != entry["sha256"]:
            raise SoptaError(
                f"{path}: input file {name} (named in {entry['field']}) changed {when} "
                f"(sha256 {entry['sha256'][:12]} -> {sha[:12]}); results made from two versions "
                "of an input would be mixed"
            )


def _build(
    registry: Registry,
    kind: str,
    section: Any,
    ctx: BuildContext,
    path: tuple[str | int, ...],
    sources: SourceMap,
    fallback: str,
) -> Any:
    """``registry.build`` with its errors located at the section's key in the config file."""
    try:
        return registry.build(kind, section, ctx)
    except ConfigFieldError as exc:
        field = (*path, *exc.field.split("."))
        raise ConfigError(
            f"{_where(sources, field, fallback)}: {_dotted(field)}: {exc.detail}"
        ) from None
    except SoptaError as exc:
        raise ConfigError(f"{_where(sources, path, fallback)}: {_dotted(path)}: {exc}") from None
    except Exception as exc:  # a plugin's bug: still one clear line, naming the section
        raise ConfigError(
            f"{_where(sources, path, fallback)}: {_dotted(path)}: building the {kind} "
            f"{getattr(section, 'type', '?')!r} failed: {type(exc).__name__}: {exc}"
        ) from exc


class _Checker:
    """Builds each distinct section once; an error names the condition only when the section
    is not the same in every condition."""

    def __init__(self, experiment: ResolvedExperiment) -> None:
        self.experiment = experiment
        self.built: dict[tuple[Any, ...], Any] = {}

    def _shared(self, path: tuple[str | int, ...]) -> bool:
        values = set()
        for agent in self.experiment.conditions.values():
            node: Any = agent
            for part in path[1:]:
                if isinstance(part, int):
                    node = node[part] if isinstance(node, list) and part < len(node) else None
                else:
                    node = getattr(node, part, None)
            values.add(node.model_dump_json() if isinstance(node, BaseModel) else repr(node))
        return len(values) <= 1

    def build(
        self,
        name: str,
        kind: str,
        section: Any,
        path: tuple[str | int, ...],
        size: int | None,
        *,
        n_actions: int | None = None,
        n_states: int | None = None,
    ) -> Any:
        key = (kind, section.model_dump_json(), size, n_actions, n_states)
        if key in self.built:
            return self.built[key]
        experiment = self.experiment
        sources = experiment.sources.get(name, {})
        ctx = BuildContext(
            config_dir=experiment.config_dir,
            observation_size=size,
            n_actions=n_actions,
            n_states=n_states,
            n_features=n_states,
        )
        try:
            component = _build(
                experiment.registry,
                kind,
                section,
                ctx,
                path,
                sources,
                sources.get((), experiment.origin),
            )
        except ConfigError as exc:
            if len(experiment.conditions) > 1 and not self._shared(path):
                raise ConfigError(f"{exc} (in condition {name!r})") from None
            raise
        self.built[key] = component
        return component

    def check(self, name: str, agent: Any) -> None:
        world = self.build(name, "world", agent.world, ("agent", "world"), None)
        if not isinstance(world, World):
            where = _where(
                self.experiment.sources.get(name, {}), ("agent", "world"), self.experiment.origin
            )
            raise ConfigError(f"{where}: agent.world: {agent.world.type!r} did not build a World")
        size = world.observation_size
        self.build(name, "explorer", agent.explorer, ("agent", "explorer"), size)
        features = self.build(
            name, "feature_learner", agent.feature_learner, ("agent", "feature_learner"), size
        )
        for index, law in enumerate(getattr(agent.actions, "laws", None) or []):
            self.build(name, "control_law", law, ("agent", "actions", "laws", index), size)
        # the learner (and the causal map) at the largest size the features can reach
        n_states = int(getattr(features, "max_units", 0) or 0) or None
        n_options = len(
            build_options(agent, self.experiment.registry, world, self.experiment.config_dir)
        )
        # a place model over the views; then the learner's states are its places
        places = None
        if getattr(agent, "places", None) is not None:
            places = self.build(
                name,
                "place_model",
                agent.places,
                ("agent", "places"),
                size,
                n_actions=n_options,
                n_states=n_states,
            )
        learner_states = getattr(places, "n_places", None) or n_states
        for kind in ("learner", "causal_map"):
            section = getattr(agent, kind, None)
            if section is not None:
                self.build(
                    name,
                    kind,
                    section,
                    ("agent", kind),
                    size,
                    n_actions=n_options,
                    n_states=learner_states,
                )


def check_experiment(experiment: ResolvedExperiment) -> None:
    """Build each condition's world, explorer, feature learner, control laws, learner and causal
    map; raise a ConfigError (file:line: dotted.path: detail) for the first that refuses its
    config."""
    checker = _Checker(experiment)
    for name, agent in experiment.conditions.items():
        checker.check(name, agent)
    input_digests(experiment)  # every input file is readable
