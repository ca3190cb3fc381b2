"""Checks before any work starts: build what is cheap, and fingerprint the input files.

``sopta validate`` and ``sopta run`` both call :func:`check_experiment`: it assembles each
condition through the run's own path (``assembly.Assembler``), without exploring: its world
(which loads and checks its map: polygons, start, goal), its explorer, its feature learner,
its control laws and options, so that a value only a component can judge (a start pose
inside a wall, a self-intersecting boundary in a map file) is reported as

    config-file:line: agent.world.start: detail

before a results directory is touched, instead of as a traceback from a worker; every section
that refuses is reported, one line each. Each distinct section is built once, however many
conditions share it. The place model, the learner and the causal map are built too, at the
largest size the features can reach (the feature learner's ``max_units`` states and
features; the run builds them again at the learned size), so that a setting only they can
judge (``qnet``'s ``device: cuda`` on a machine without CUDA) is refused by ``sopta
validate``, not after exploration. The budgets are checked last (``budgets``).

:func:`input_digests` hashes every file a config refers to (``ComponentConfig.input_files``):
the digests are part of the experiment's identity, so a results directory refuses to resume
after one of them changed.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from .._base.errors import ConfigError, SoptaError
from .._config.models import ResolvedExperiment
from .._config.records import ComponentConfig
from .assembly import Assembler, AssemblyError, dotted, seeds_for
from .budgets import check_budgets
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
            seen.setdefault(Path(os.path.abspath(file)), dotted(path))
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


class _Checker:
    """Assembles each condition as a run does (:class:`Assembler`, the one path), without
    exploring: each distinct section is built once, and an error names the condition only
    when the section is not the same in every condition."""

    def __init__(self, experiment: ResolvedExperiment) -> None:
        self.experiment = experiment
        self.built: dict[tuple[Any, ...], Any] = {}

    def _shared(self, path: tuple[str | int, ...]) -> bool:
        """Whether the section at ``path`` (``agent.<...>``) is alike in every condition."""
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

    def check(self, name: str, agent: Any) -> list[str]:
        """Every error of condition ``name``, located (none: it assembles)."""
        experiment = self.experiment
        errors: list[AssemblyError] = []
        assembler = Assembler(
            agent,
            experiment.registry,
            experiment.config_dir,
            sources=experiment.sources.get(name, {}),
            origin=experiment.origin,
            cache=self.built,
            errors=errors,
        )
        world = assembler.world()
        if world is not None:  # everything else is sized by the world
            assembler.explorer(world)
            features = assembler.feature_learner(world)
            if features is not None:
                # the learner (and the causal map, the place model) at the largest size the
                # features can reach: the run builds them again at the learned size
                largest = int(getattr(features, "max_units", 0) or 0) or None
                assembler.agent(
                    features,
                    seeds_for(int(experiment.config.seed), 0),
                    world=world,
                    n_features=largest,
                    n_states=largest,
                )
        several = len(experiment.conditions) > 1
        return [
            f"{exc} (in condition {name!r})" if several and not self._shared(exc.path) else str(exc)
            for exc in errors
        ]


def check_experiment(experiment: ResolvedExperiment) -> None:
    """Assemble each condition's world, explorer, feature learner, control laws and options,
    place model, learner and causal map; raise a ConfigError with a line (file:line:
    dotted.path: detail) for every section that refuses its config."""
    checker = _Checker(experiment)
    errors: list[str] = []
    for name, agent in experiment.conditions.items():
        errors.extend(e for e in checker.check(name, agent) if e not in errors)
    if errors:
        raise ConfigError("\n".join(errors))
    input_digests(experiment)  # every input file is readable
    check_budgets(experiment)
