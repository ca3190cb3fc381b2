"""Experiment configs: YAML files validated by pydantic models assembled from the registry.

An experiment file names each component by ``type:`` with its parameters. Every plugin
contributes the model of its own section; here they are joined into discriminated unions, so
that the full schema follows whatever plugins are installed. Conditions are written as
overrides of the base agent; a file may ``extends:`` another; command-line overrides use dotted
paths. Every error points at the file, line and dotted path that caused it.

Merge rule (files, conditions, overrides alike): mappings merge key by key, anything else is
replaced, and a mapping whose ``type`` changes is replaced whole (switching ``gng`` to ``som``
drops the GNG-only keys instead of refusing them as unknown). A condition set to null is left
out (one inherited through ``extends:``, say).
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

import yaml
from pydantic import (
    BaseModel,
    BeforeValidator,
    Field,
    ValidationError,
    create_model,
    model_validator,
)

from .._base.errors import ConfigError, PluginError
from .records import ComponentConfig, ConfigModel
from .registry import Registry, did_you_mean, get_registry
from .safe_yaml import SourceMap, load_yaml_file, parse_yaml_text
from .sweep import GridPoint, SweepKey, grid_points, parse_sweep

__all__ = [
    "MAX_EPISODES",
    "MAX_NAME",
    "MAX_RUNS",
    "ResolvedExperiment",
    "apply_override",
    "build_models",
    "load_experiment",
    "name_problem",
]

#: the most runs (and feature sets) and training episodes per run a config may ask for
MAX_RUNS = 10_000
MAX_EPISODES = 1_000_000
#: the longest experiment or condition name (each becomes one directory name)
MAX_NAME = 64


def name_problem(name: object, *, dots: bool) -> str | None:
    """Why ``name`` cannot be an experiment (``dots``) or condition name, or None.

    A name is a name, not a path: it becomes one directory (``runs/<name>``,
    ``conditions/<name>``), so it must be a single portable directory name -- ASCII letters,
    digits, ``_`` and ``-`` (and ``.`` inside an experiment name), at most MAX_NAME characters,
    never ``.`` or ``..`` and never starting with ``.`` (sopta's own hidden files) or ``-``."""
    allowed = "letters, digits, _ or -" + (" or ." if dots else "")
    if not isinstance(name, str) or not name:
        return "must be a non-empty string"
    if len(name) > MAX_NAME:
        return f"is {len(name)} characters long; a name has at most {MAX_NAME}"
    extra = "_-." if dots else "_-"
    if not all(c.isascii() and (c.isalnum() or c in extra) for c in name):
        return f"must be ASCII {allowed} (it names a directory, not a path)"
    if name[0] in ".-":
        return "must not start with . or - (it names a directory, not a path)"
    return None


def _loop_switch(value: Any) -> Any:
    """YAML reads a bare ``off`` as false (and ``on`` as true): accept those for the switch."""
    if value is False:
        return "off"
    if value is True:
        return "auto"
    return value


#: the experiment's ``compiled`` switch
_EpisodeLoop = Annotated[Literal["auto", "off"], BeforeValidator(_loop_switch)]


class _Strict(ConfigModel):
    """The core's own sections: the same rules as every plugin's (finite floats, strict
    numbers, no unknown keys)."""


class PrimitiveActions(_Strict):
    """Each primitive action is an option that lasts one step (the paper's baseline)."""

    type: Literal["primitive"] = "primitive"


class EvaluationConfig(_Strict):
    """How runs are evaluated and summarised."""

    final_window: int = Field(
        50,
        gt=0,
        le=MAX_EPISODES,
        description="episodes at the end of each run averaged into final_return",
    )
    greedy: bool = Field(
        True,
        description="after training, run greedy episodes (greedy_episodes of them) and record "
        "the first one's trajectory",
    )
    greedy_episodes: int = Field(
        1,
        gt=0,
        le=1000,
        description="greedy episodes after training, each from a generator of its own; the "
        "summary reports the share that reached the goal and its interval over runs",
    )
    greedy_starts: Literal["start", "random"] = Field(
        "start",
        description="where the greedy episodes start: 'start', the world's start pose; "
        "'random', a random free pose per episode (World.reset(rng, random_start=True)): a "
        "teleport, a privilege of the evaluation that no robot has",
    )
    greedy_every: int | None = Field(
        None,
        gt=0,
        le=MAX_EPISODES,
        description="also run a greedy episode after every this many training episodes (it "
        "learns nothing and changes no training number) and report when the greedy policy "
        "first reached the goal; null: only after training",
    )

    keep_trajectories: list[Literal["greedy"] | Annotated[int, Field(ge=0, lt=MAX_EPISODES)]] = (
        Field(
            default_factory=list,
            description="episodes whose every step each run keeps for sopta replay (poses, "
            "sensations, rewards, options): 'greedy' (the first greedy episode) and training "
            "episode numbers (0-based); none by default",
        )
    )

    @model_validator(mode="after")
    def _greedy_episodes_need_greedy(self) -> EvaluationConfig:
        if "greedy" in self.keep_trajectories and not self.greedy:
            raise ValueError(
                "keep_trajectories names 'greedy' with greedy: false (no greedy episode is run)"
            )
        if len(set(self.keep_trajectories)) != len(self.keep_trajectories):
            raise ValueError("keep_trajectories names an episode twice")
        if not self.greedy and self.greedy_episodes != 1:
            raise ValueError(
                f"greedy_episodes: {self.greedy_episodes} with greedy: false (no greedy episode "
                "is run); set greedy: true or drop greedy_episodes"
            )
        return self


@dataclass(frozen=True)
class ConfigModels:
    """The pydantic models of this registry's configs."""

    experiment: type[BaseModel]
    agent: type[BaseModel]
    #: dotted component position -> kind, for friendly "unknown type" errors
    positions: dict[str, str]


def _union(models: Sequence[type[ComponentConfig]], kind: str) -> Any:
    if not models:
        return Annotated[ComponentConfig, Field(description=f"no {kind} plugin is installed")]
    if len(models) == 1:
        return models[0]
    return Annotated[Union[tuple(models)], Field(discriminator="type")]  # noqa: UP007


def build_models(registry: Registry) -> ConfigModels:
    """Assemble the experiment model from every component the registry knows."""
    by_kind = {
        kind: [c.spec.config_model for c in registry.components(kind).values()]
        for kind in registry.kinds()
    }
    law_union = _union(by_kind["control_law"], "control_law")
    # the default high-level action is what the control-law plugins say it is (default_order)
    default_laws = sorted(
        (c.spec for c in registry.components("control_law").values()),
        key=lambda spec: (spec.default_order is None, spec.default_order, spec.name),
    )
    law_defaults = [s.config_model() for s in default_laws if s.default_order is not None]
    laws_default: Any = (
        Field(
            default_factory=lambda: list(law_defaults),
            min_length=1,
            description="control laws each option runs in order, bound to its primitive "
            "(default: the laws the control-law plugins mark with default_order)",
        )
        if law_defaults
        else Field(
            min_length=1,
            description="control laws each option runs in order, bound to its primitive (no "
            "installed plugin gives defaults: name them)",
        )
    )
    option_actions = create_model(
        "OptionActions",
        __base__=_Strict,
        __doc__="High-level actions: one option per primitive, running the control laws in order "
        "(with the paper's laws, its tf-<action>-then-hillclimb).",
        type=(_OPTIONS_LITERAL, "options"),
        laws=(list[law_union], laws_default),  # type: ignore[valid-type]
        block_self_loops=(
            bool,
            Field(
                False,
                description="an option that ended in the distinctive state it started from is "
                "not offered there again until the robot reaches another state (initiation "
                "sets learned within the episode; learners choose among the offered options)",
            ),
        ),
        max_repeats=(
            int | None,
            Field(
                None,
                ge=1,
                description="an option is offered at most this many times per episode in the "
                "same distinctive state (ends cycles of options); null: no limit",
            ),
        ),
    )
    actions_union = Annotated[
        Union[PrimitiveActions, option_actions],  # noqa: UP007
        Field(discriminator="type"),
    ]
    map_models = by_kind["causal_map"]
    map_type: Any = Optional[_union(map_models, "causal_map")]  # noqa: UP045
    map_default: Any = Field(None, description="no causal map plugin is installed")
    if map_models:
        default_map = next(
            (m for m in map_models if m.model_fields["type"].default == "transition_counts"),
            map_models[0],
        )
        map_default = Field(
            default_factory=default_map,
            description="records every option the agent executes (sopta inspect, the option "
            "graph, planning); null records nothing",
        )
    places_type: Any = Optional[_union(by_kind["place_model"], "place_model")]  # noqa: UP045
    agent = create_model(
        "AgentConfig",
        __base__=_Strict,
        __doc__="One agent: world, exploration, perceptual features, actions and learner.",
        world=(_union(by_kind["world"], "world"), Field(description="robot, environment, task")),
        explorer=(
            _union(by_kind["explorer"], "explorer"),
            Field(description="exploration with primitive actions that trains the features"),
        ),
        feature_learner=(
            _union(by_kind["feature_learner"], "feature_learner"),
            Field(description="self-organizing map whose winner is the RL state"),
        ),
        actions=(actions_union, Field(description="primitive actions or high-level options")),
        learner=(_union(by_kind["learner"], "learner"), Field(description="the RL algorithm")),
        causal_map=(map_type, map_default),
        places=(
            places_type,
            Field(
                None,
                description="the topological level: a place model whose place is the "
                "learner's state instead of the raw winner (fitted on "
                "place_exploration_episodes random-option episodes before the task); null: "
                "the winner, the paper's state",
            ),
        ),
        place_exploration_episodes=(
            int,
            Field(
                100,
                ge=1,
                le=100_000,
                description="episodes of random options from the world's start that the place "
                "model is fitted on (only with places)",
            ),
        ),
        places_refit_every=(
            Optional[int],  # noqa: UP045
            Field(
                None,
                ge=1,
                le=100_000,
                description="every this many task episodes the place model refits on the "
                "exploration and the task's own episodes so far (PlaceModel.refit); null: "
                "never (only with places)",
            ),
        ),
        train_features_during_task=(
            bool,
            Field(False, description="keep training the feature learner during the task"),
        ),
    )
    runner_models = by_kind["runner"]
    tracker_union = _union(by_kind["tracker"], "tracker")
    runner_default: Any = ...
    if any(m.model_fields["type"].default == "local" for m in runner_models):
        local = next(m for m in runner_models if m.model_fields["type"].default == "local")
        runner_default = Field(default_factory=local, description="how runs are executed")
    experiment = create_model(
        "ExperimentConfig",
        __base__=_Strict,
        __doc__="An experiment: every condition x every run of one agent config.",
        name=(str | None, Field(None, description="experiment name (default: the file's stem)")),
        description=(str, Field("", description="free text")),
        seed=(
            int,
            Field(
                0, ge=0, lt=2**63, description="base seed; run r uses seeds derived from (seed, r)"
            ),
        ),
        # sizes are bounded here, at validation, not by a failure (or the memory) mid-run
        runs=(
            int,
            Field(20, gt=0, le=MAX_RUNS, description="independent runs (seeds) per condition"),
        ),
        episodes=(
            int,
            Field(500, gt=0, le=MAX_EPISODES, description="training episodes per run"),
        ),
        feature_sets=(
            int | None,
            Field(
                None,
                gt=0,
                le=MAX_RUNS,
                description="learn this many feature sets and spread the runs over them (each "
                "shared by runs / feature_sets task runs; the paper's 'runs for one feature "
                "set'); null: one feature set per run",
            ),
        ),
        plugins=(
            list[str] | None,
            Field(None, description="load only these plugins (entry-point names)"),
        ),
        runner=(_union(runner_models, "runner"), runner_default),
        compiled=(
            _EpisodeLoop,
            Field(
                "auto",
                description="the episode loop: auto runs whole episodes compiled where every "
                "component of a condition has a compiled form (the same numbers; result.json's "
                "episode_path says which ran and why), off always the Python loop",
            ),
        ),
        tracking=(
            list[tracker_union],  # type: ignore[valid-type]
            Field(
                default_factory=list,
                description="trackers that follow the experiment as it runs (tensorboard, "
                "mlflow; docs/tracking.md); they change no result; none by default",
            ),
        ),
        evaluation=(EvaluationConfig, Field(default_factory=EvaluationConfig)),
        agent=(agent, Field(description="the base agent that every condition varies")),
        conditions=(
            dict[str, dict[str, Any]],
            Field(
                default_factory=dict,
                description="named variants of the base agent, each a mapping of overrides "
                "(dotted keys under 'agent', or nested mappings); none = one condition 'default'",
            ),
        ),
        sweep=(
            dict[str, list[Any]] | None,
            Field(
                None,
                description="a grid of conditions: dotted keys under 'agent' -> lists of values; "
                "every combination is a condition (crossed with each of 'conditions' when given), "
                "named from its values (docs/configs.md, 'Grids')",
            ),
        ),
    )
    positions = {
        "agent.world": "world",
        "agent.explorer": "explorer",
        "agent.feature_learner": "feature_learner",
        "agent.learner": "learner",
        "agent.causal_map": "causal_map",
        "agent.places": "place_model",
        "agent.actions.laws.*": "control_law",
        "runner": "runner",
        "tracking.*": "tracker",
    }
    return ConfigModels(experiment=experiment, agent=agent, positions=positions)


_OPTIONS_LITERAL: Any = Literal["options"]


# -- merging ---------------------------------------------------------------------------------
def _prefix(sources: SourceMap, prefix: tuple[str | int, ...]) -> SourceMap:
    return {(*prefix, *path): loc for path, loc in sources.items()}


def _drop_under(sources: SourceMap, prefix: tuple[str | int, ...]) -> None:
    n = len(prefix)
    for path in [p for p in sources if p[:n] == prefix and len(p) > n]:
        del sources[path]


def deep_merge(
    base: Any,
    over: Any,
    base_sources: SourceMap,
    over_sources: SourceMap,
    path: tuple[str | int, ...] = (),
) -> Any:
    """Merge ``over`` onto ``base`` (see the module docstring); sources are updated in place."""
    if isinstance(base, dict) and isinstance(over, dict):
        if "type" in over and base.get("type") != over["type"]:
            _drop_under(base_sources, path)
            base_sources.update({p: s for p, s in over_sources.items() if p[: len(path)] == path})
            return copy.deepcopy(over)
        merged = dict(base)
        for key, value in over.items():
            sub = (*path, key)
            if key in merged:
                merged[key] = deep_merge(merged[key], value, base_sources, over_sources, sub)
            else:
                merged[key] = copy.deepcopy(value)
                base_sources.update({p: s for p, s in over_sources.items() if p[: len(sub)] == sub})
            if sub in over_sources:
                base_sources[sub] = over_sources[sub]
        return merged
    _drop_under(base_sources, path)
    base_sources.update({p: s for p, s in over_sources.items() if p[: len(path)] == path})
    return copy.deepcopy(over)


def _nest(dotted: str, value: Any) -> dict[str, Any]:
    keys = dotted.split(".")
    if any(not k for k in keys):
        raise ConfigError(f"override {dotted!r}: empty key in dotted path")
    nested: Any = value
    for key in reversed(keys):
        nested = {key: nested}
    return nested


def _expand_dotted(
    data: Mapping[str, Any], sources: SourceMap, origin_path: tuple
) -> tuple[dict, SourceMap]:
    """Turn {"a.b": 1, "c": {...}} into nested mappings, carrying the key locations."""
    result: dict[str, Any] = {}
    new_sources: SourceMap = {}
    for key, value in data.items():
        loc = sources.get((*origin_path, key), "")
        keys = tuple(str(key).split("."))
        nested = _nest(str(key), value)
        sub_sources = {
            p[len(origin_path) + 1 :]: s
            for p, s in sources.items()
            if p[: len(origin_path) + 1] == (*origin_path, key)
        }
        shifted: SourceMap = {(*keys, *p): s for p, s in sub_sources.items()}
        for i in range(1, len(keys) + 1):
            shifted[keys[:i]] = loc
        result = deep_merge(result, nested, new_sources, shifted)
    return result, new_sources


def apply_override(data: dict[str, Any], sources: SourceMap, assignment: str) -> dict[str, Any]:
    """Apply one command-line override ``dotted.key=value`` (value parsed as YAML)."""
    if "=" not in assignment:
        raise ConfigError(f"override {assignment!r}: expected dotted.key=value")
    key, raw = assignment.split("=", 1)
    key = key.strip()
    origin = f"<command line '{assignment}'>"
    value, _ = parse_yaml_text(raw, origin) if raw.strip() else (None, {})
    keys = tuple(key.split("."))
    over = _nest(key, value)
    over_sources: SourceMap = {keys[:i]: origin for i in range(1, len(keys) + 1)}
    if isinstance(value, dict):
        for sub in _paths(value):
            over_sources[(*keys, *sub)] = origin
    # ``x.type=som`` replaces the whole section x, like a mapping with a new type
    if keys[-1] == "type" and len(keys) > 1:
        parent = _get(data, keys[:-1])
        if isinstance(parent, dict) and parent.get("type") != value:
            over = _nest(".".join(keys[:-1]), {"type": value})
    return deep_merge(data, over, sources, over_sources)


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    out = []
    if isinstance(value, dict):
        for k, v in value.items():
            out.append((*prefix, k))
            out.extend(_paths(v, (*prefix, k)))
    return out


def _get(data: Any, keys: Sequence[str | int]) -> Any:
    for key in keys:
        if not isinstance(data, dict) or key not in data:
            return None
        data = data[key]
    return data


# -- loading ---------------------------------------------------------------------------------
def _load_with_extends(path: Path, chain: tuple[Path, ...] = ()) -> tuple[dict, SourceMap]:
    path = path.resolve() if path.is_absolute() else path
    if path.resolve() in [p.resolve() for p in chain]:
        cycle = " -> ".join(str(p) for p in (*chain, path))
        raise ConfigError(f"{path}: 'extends' cycle: {cycle}")
    data, sources = load_yaml_file(path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{sources.get((), path)}: an experiment config must be a mapping")
    if "extends" not in data:
        return data, sources
    parents = data.pop("extends")
    loc = sources.pop(("extends",), str(path))
    if isinstance(parents, str):
        parents = [parents]
    if not isinstance(parents, list) or not all(isinstance(p, str) for p in parents):
        raise ConfigError(f"{loc}: extends: expected a file name or a list of file names")
    merged: dict[str, Any] = {}
    merged_sources: SourceMap = {}
    for parent in parents:
        parent_path = Path(os.path.normpath(path.parent / parent))
        if not parent_path.is_file():
            raise ConfigError(f"{loc}: extends: no such file {parent_path}")
        pdata, psources = _load_with_extends(parent_path, (*chain, path))
        merged = deep_merge(merged, pdata, merged_sources, psources)
    sources = {p: s for p, s in sources.items() if p[:1] != ("extends",)}
    merged = deep_merge(merged, data, merged_sources, sources)
    return merged, merged_sources


@dataclass
class ResolvedExperiment:
    """A validated experiment: the config and each condition's full agent config."""

    config: Any  # ExperimentConfig instance
    conditions: dict[str, Any]  # name -> AgentConfig instance
    registry: Registry
    path: Path | None
    raw: dict[str, Any] = field(default_factory=dict)
    #: condition -> where each key of its agent came from (paths relative to ``agent``)
    sources: dict[str, SourceMap] = field(default_factory=dict)
    #: where the experiment came from, for errors that no key explains
    origin: str = ""
    #: with ``sweep:``: the grid's keys and each grid condition's base condition and values
    grid: dict[str, Any] | None = None

    @property
    def name(self) -> str:
        return str(self.config.name)

    @property
    def config_dir(self) -> Path:
        return self.path.parent if self.path is not None else Path.cwd()

    def resolved_dict(self) -> dict[str, Any]:
        """The whole config with every default filled in, as plain JSON-able data."""
        data = self.config.model_dump(mode="json")
        data["conditions_resolved"] = {
            name: agent.model_dump(mode="json") for name, agent in self.conditions.items()
        }
        return data


def _section_model(model: Any, data: Any, path: Sequence[str | int]) -> Any:
    """The config model of the section at ``path`` in ``data`` (for a union of component
    configs: the one whose ``type`` the data names), or None when it cannot be told."""
    node: Any = data
    for part in path:
        if isinstance(part, int):  # a list item: the model is the item model already
            node = node[part] if isinstance(node, list) and part < len(node) else None
            continue
        fields = getattr(model, "model_fields", None)
        if not fields or part not in fields:
            return None
        node = node.get(part) if isinstance(node, dict) else None
        model = _model_for(fields[part].annotation, node)
    return model


def _model_for(annotation: Any, node: Any) -> Any:
    import typing

    stack, models = [annotation], []
    while stack:
        item = stack.pop()
        if isinstance(item, type) and issubclass(item, BaseModel):
            models.append(item)
        else:
            stack.extend(typing.get_args(item))
    if len(models) == 1:
        return models[0]
    tag = node.get("type") if isinstance(node, dict) else None
    for candidate in models:
        field_ = candidate.model_fields.get("type")
        if field_ is not None and field_.default == tag:
            return candidate
    return None


def _format_errors(
    exc: ValidationError,
    data: Any,
    sources: SourceMap,
    fallback: str = "",
    display_prefix: tuple[str, ...] = (),
    suffix: str = "",
    model: Any = None,
) -> str:
    lines = []
    for error in exc.errors():
        loc = _error_path(error, data)
        where = fallback
        for n in range(len(loc), -1, -1):
            if tuple(loc[:n]) in sources:
                where = sources[tuple(loc[:n])]
                break
        dotted = ".".join(str(p) for p in (*display_prefix, *loc)) or "(top level)"
        message = error["msg"]
        if error["type"] == "extra_forbidden":
            section = _section_model(model, data, loc[:-1]) if loc else None
            fields = [f for f in getattr(section, "model_fields", {}) if f != "type"]
            guess = did_you_mean(str(loc[-1]), fields) if loc else ""
            message = (
                f"unknown key (not a field of this section; {guess.strip()})"
                if guess
                else ("unknown key (not a field of this section)")
            )
            if fields and not guess:
                message += f"; its keys: {', '.join(fields)}"
        elif error["type"] in ("int_type", "float_type", "bool_type"):
            wanted = {
                "int_type": "an integer",
                "float_type": "a number",
                "bool_type": "true or false",
            }
            message = f"expected {wanted[error['type']]}, got {_shown(error.get('input'))}"
        elif error["type"] == "finite_number":
            message = (
                f"must be a finite number, got {error.get('input')!r} "
                "(NaN and infinity are refused)"
            )
        elif error["type"] == "union_tag_invalid":
            ctx = error.get("ctx", {})
            dotted += ".type"
            tags = [t.strip(" '\"") for t in str(ctx.get("expected_tags", "")).split(",")]
            guess = did_you_mean(str(ctx.get("tag")), tags)
            message = f"unknown type {ctx.get('tag')!r}; {guess}known: {ctx.get('expected_tags')}"
        lines.append(f"{where}: {dotted}: {message}{suffix}")
    return "\n".join(lines)


def _error_path(error: Any, data: Any) -> list[str | int]:
    """Where in ``data`` a pydantic error is, without the tags discriminated unions insert."""
    loc: list[str | int] = []
    node = data
    for part in error["loc"]:
        if isinstance(node, dict) and part not in node and node.get("type") == part:
            continue
        loc.append(part)
        node = (
            node.get(part)
            if isinstance(node, dict)
            else (
                node[part]
                if isinstance(node, list) and isinstance(part, int) and part < len(node)
                else None
            )
        )
    return loc


def _shown(value: Any) -> str:
    """A value as the user wrote it in YAML (true, 'text', 2.5)."""
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return f"the string {value!r}"
        if "e" in value.lower() and "." not in value:  # YAML 1.1 reads 1e5 as a string
            return f"the string {value!r} (YAML needs a dot in an exponent number: 1.0e+5)"
        return f"the string {value!r} (write the number without quotes)"
    return f"{type(value).__name__} {value!r}"


def _check_types(data: Any, registry: Registry, sources: SourceMap, fallback: str) -> None:
    """Refuse unknown ``type:`` values with the list of known ones, before pydantic."""
    agent = data.get("agent") if isinstance(data, dict) else None
    checks: list[tuple[tuple, str, Any]] = []
    if isinstance(agent, dict):
        for key in ("world", "explorer", "feature_learner", "learner"):
            if key in agent:
                checks.append((("agent", key), key, agent[key]))
        actions = agent.get("actions")
        if isinstance(actions, dict) and isinstance(actions.get("laws"), list):
            for i, law in enumerate(actions["laws"]):
                checks.append((("agent", "actions", "laws", i), "control_law", law))
    if isinstance(data, dict) and "runner" in data:
        checks.append((("runner",), "runner", data["runner"]))
    if isinstance(data, dict) and isinstance(data.get("tracking"), list):
        for i, tracker in enumerate(data["tracking"]):
            checks.append((("tracking", i), "tracker", tracker))
    for path, kind, section in checks:
        dotted = ".".join(str(p) for p in path)
        where = sources.get(path, fallback)
        if not isinstance(section, dict):
            raise ConfigError(f"{where}: {dotted}: expected a mapping with a 'type:' key")
        name = section.get("type")
        known = ", ".join(registry.components(kind)) or "none installed"
        if name is None:
            raise ConfigError(f"{where}: {dotted}: missing 'type:' (known {kind} types: {known})")
        if not isinstance(name, str) or name not in registry.components(kind):
            where = sources.get((*path, "type"), where)
            raise ConfigError(
                f"{where}: {dotted}.type: {registry.unknown_message(kind, str(name))}"
            )
        problem = registry.unusable_reason(kind, name)
        if problem is not None:
            where = sources.get((*path, "type"), where)
            raise ConfigError(f"{where}: {dotted}.type: {problem}")


def _components_named(data: Any, sources: SourceMap, fallback: str) -> list[tuple[str, str, str]]:
    """(kind, name, where) of every component the experiment names, conditions included, and
    the default causal map (``transition_counts``) unless ``agent.causal_map`` is set: with
    ``plugins:``, each must come from a listed plugin."""
    if not isinstance(data, dict):
        return []
    found: list[tuple[str, str, str]] = []

    def add(path: tuple, kind: str, section: Any) -> None:
        if isinstance(section, dict) and isinstance(section.get("type"), str):
            where = sources.get((*path, "type"), sources.get(path, fallback))
            found.append((kind, section["type"], f"{where}: {'.'.join(map(str, path))}"))

    agents: list[tuple[tuple, Any]] = [(("agent",), data.get("agent"))]
    conditions = data.get("conditions")
    if isinstance(conditions, dict):
        for name, condition in conditions.items():
            if isinstance(condition, dict):
                agents.append((("conditions", name, "agent"), condition.get("agent")))
    sets_map = False
    for prefix, agent in agents:
        if not isinstance(agent, dict):
            continue
        for key in ("world", "explorer", "feature_learner", "learner", "causal_map"):
            add((*prefix, key), key, agent.get(key))
        sets_map = sets_map or "causal_map" in agent
        actions = agent.get("actions")
        if isinstance(actions, dict) and isinstance(actions.get("laws"), list):
            for i, law in enumerate(actions["laws"]):
                add((*prefix, "actions", "laws", i), "control_law", law)
    add(("runner",), "runner", data.get("runner"))
    trackers = data.get("tracking")
    for i, tracker in enumerate(trackers if isinstance(trackers, list) else []):
        add(("tracking", i), "tracker", tracker)
    if not sets_map:
        where = sources.get(("plugins",), fallback)
        found.append(("causal_map", "transition_counts", f"{where}: agent.causal_map's default"))
    return found


def _validate(model: type[BaseModel], data: Any, sources: SourceMap, fallback: str) -> Any:
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_errors(exc, data, sources, fallback, model=model)) from None


def resolve(
    data: dict[str, Any],
    sources: SourceMap,
    *,
    origin: str,
    path: Path | None,
    registry: Registry | None = None,
) -> ResolvedExperiment:
    """Validate raw experiment data (after extends and overrides) and resolve its conditions."""
    if registry is None:
        plugins = data.get("plugins")
        if plugins is not None:
            if not isinstance(plugins, list) or not all(isinstance(p, str) for p in plugins):
                raise ConfigError(
                    f"{sources.get(('plugins',), origin)}: plugins: expected a list of names"
                )
            try:
                registry = get_registry(plugins, selected_by=sources.get(("plugins",), origin))
            except PluginError as exc:
                raise ConfigError(f"{sources.get(('plugins',), origin)}: plugins: {exc}") from None
        else:
            registry = get_registry()
    models = build_models(registry)
    if isinstance(data.get("conditions"), dict):
        # a condition set to null is left out (one inherited through extends:, say)
        data = {
            **data,
            "conditions": {k: v for k, v in data["conditions"].items() if v is not None},
        }
    missing = registry.missing_plugins(_components_named(data, sources, origin))
    if missing is not None:
        raise ConfigError(f"{sources.get(('plugins',), origin)}: {missing}")
    _check_types(data, registry, sources, origin)
    config = _validate(models.experiment, data, sources, origin)
    if config.name is None:
        config = config.model_copy(update={"name": path.stem if path else "experiment"})
    problem = name_problem(config.name, dots=True)
    if problem is not None:
        where = sources.get(("name",), origin)
        hint = "" if "name" in data else " (the name comes from the file's name: set name:)"
        raise ConfigError(f"{where}: name: {config.name!r} {problem}{hint}")
    if config.feature_sets is not None and config.runs % config.feature_sets:
        where = sources.get(("feature_sets",), sources.get(("runs",), origin))
        raise ConfigError(
            f"{where}: feature_sets: {config.runs} runs cannot be spread evenly over "
            f"{config.feature_sets} feature sets (runs must be a multiple of feature_sets)"
        )
    beyond = [k for k in config.evaluation.keep_trajectories if k != "greedy"]
    beyond = [k for k in beyond if k >= config.episodes]
    if beyond:
        where = sources.get(("evaluation", "keep_trajectories"), origin)
        raise ConfigError(
            f"{where}: evaluation.keep_trajectories: episode {beyond[0]} is not a training "
            f"episode (episodes: {config.episodes}, numbered 0..{config.episodes - 1})"
        )
    base_agent = data.get("agent", {})
    conditions: dict[str, Any] = {}
    condition_sources: dict[str, SourceMap] = {}
    raw_conditions = data.get("conditions") or {"default": {}}
    for name, overrides in raw_conditions.items():
        where = sources.get(("conditions", name), origin)
        problem = name_problem(name, dots=False)
        if problem is not None:
            raise ConfigError(f"{where}: conditions: name {name!r} {problem}")
        if not isinstance(overrides, dict):
            raise ConfigError(f"{where}: conditions.{name}: expected a mapping of overrides")
        expanded, exp_sources = _expand_dotted(overrides, sources, ("conditions", name))
        bad = [k for k in expanded if k != "agent"]
        if bad:
            raise ConfigError(
                f"{where}: conditions.{name}: a condition may only override keys under 'agent' "
                f"(got {', '.join(bad)})"
            )
        agent_sources: SourceMap = {p[1:]: s for p, s in sources.items() if p[:1] == ("agent",)}
        cond_sources = {p[1:]: s for p, s in exp_sources.items() if p[:1] == ("agent",)}
        merged = deep_merge(
            copy.deepcopy(base_agent), expanded.get("agent", {}), agent_sources, cond_sources
        )
        _check_types({"agent": merged}, registry, _prefix(agent_sources, ("agent",)), where)
        condition_sources[name] = {
            **_prefix(agent_sources, ("agent",)),
            (): sources.get(("agent",), where),
        }
        try:
            conditions[name] = models.agent.model_validate(merged)
        except ValidationError as exc:
            message = _format_errors(
                exc,
                merged,
                agent_sources,
                where,
                ("agent",),
                f" (in condition {name!r})",
                model=models.agent,
            )
            raise ConfigError(message) from None
    grid: dict[str, Any] | None = None
    if data.get("sweep") is not None:
        grid_of = _Grid(models, registry, base_agent, sources)
        grid = grid_of.expand(data, raw_conditions, origin)
        conditions, condition_sources = grid_of.agents, grid_of.sources
    return ResolvedExperiment(
        config=config,
        conditions=conditions,
        registry=registry,
        path=path,
        raw=data,
        sources=condition_sources,
        origin=origin,
        grid=grid,
    )


class _Grid:
    """The conditions of ``sweep:`` (docs/configs.md, "Grids"): every grid point, crossed with
    each of ``conditions:`` when given (named ``CONDITION-POINT``; the point's values are
    merged over the condition's overrides), each validated like any condition. A key that does
    not apply to a point (an unknown key of the section the point's other values chose:
    ``max_nodes`` for a SOM) is dropped for that point, and the points that then coincide are
    one condition; a key that applies to no point is an error."""

    def __init__(
        self, models: ConfigModels, registry: Registry, base_agent: Any, sources: SourceMap
    ) -> None:
        self.models, self.registry, self.base_agent = models, registry, base_agent
        self.base_sources = sources
        self.agents: dict[str, Any] = {}
        self.sources: dict[str, SourceMap] = {}

    def expand(self, data: dict[str, Any], raw_conditions: dict[str, Any], origin: str) -> dict:
        """Fill ``agents`` and ``sources`` with the grid's conditions; return the grid (its
        keys, and each grid condition's base condition and values) for the summary."""
        sources = self.base_sources
        where = sources.get(("sweep",), origin)
        keys = parse_sweep(data["sweep"], sources, origin)
        crossed = bool(data.get("conditions"))
        points = grid_points(keys, len(raw_conditions), where)
        applied_anywhere: set[str] = set()
        grid: dict[str, Any] = {"keys": [k.key for k in keys], "conditions": {}}
        for base, overrides in raw_conditions.items():
            expanded = _expand_dotted(overrides, sources, ("conditions", base))
            for point in points:
                applied = frozenset(k.key for k in keys)
                while True:
                    name = point.name(keys, applied)
                    name = f"{base}-{name}" if crossed else name
                    try:
                        agent, agent_sources = self._validated(
                            name, expanded, keys, point, applied, where
                        )
                    except _NotApplying as exc:
                        applied = applied - exc.keys
                        continue
                    break
                applied_anywhere |= applied
                if name in self.agents:
                    continue  # the same values once the keys that do not apply are dropped
                self.agents[name] = agent
                self.sources[name] = {
                    **_prefix(agent_sources, ("agent",)),
                    (): sources.get(("agent",), where),
                }
                values = point.values(keys, applied)
                grid["conditions"][name] = {
                    "condition": base if crossed else None,
                    "values": values,
                }
        for key in keys:
            if key.key not in applied_anywhere:
                raise ConfigError(
                    f"{key.where}: sweep: {key.key}: applies to no grid point (an unknown key of "
                    "its section in every one)"
                )
        return grid

    def _validated(
        self,
        name: str,
        condition: tuple[dict[str, Any], SourceMap],
        keys: tuple[SweepKey, ...],
        point: GridPoint,
        applied: frozenset[str],
        where: str,
    ) -> tuple[Any, SourceMap]:
        """The grid condition's agent config and where its keys came from (a point's value:
        its line in the sweep); :class:`_NotApplying` names the keys to drop."""
        point_sources: SourceMap = {
            ("p", k.key): k.value_where[i]
            for k, i in zip(keys, point.choice, strict=True)
            if k.key in applied
        }
        over, over_sources = _expand_dotted(point.values(keys, applied), point_sources, ("p",))
        expanded, exp_sources = copy.deepcopy(condition[0]), dict(condition[1])
        overrides = deep_merge(expanded, over, exp_sources, over_sources)
        agent_sources: SourceMap = {
            p[1:]: s for p, s in self.base_sources.items() if p[:1] == ("agent",)
        }
        cond_sources = {p[1:]: s for p, s in exp_sources.items() if p[:1] == ("agent",)}
        merged = deep_merge(
            copy.deepcopy(self.base_agent), overrides.get("agent", {}), agent_sources, cond_sources
        )
        _check_types({"agent": merged}, self.registry, _prefix(agent_sources, ("agent",)), where)
        try:
            return self.models.agent.model_validate(merged), agent_sources
        except ValidationError as exc:
            paths = {tuple(_error_path(e, merged)): e["type"] for e in exc.errors()}
            foreign = frozenset(
                k.key
                for k in keys
                if k.key in applied and paths.get(k.path[1:]) == "extra_forbidden"
            )
            if foreign and len(foreign) == len(paths):
                raise _NotApplying(foreign) from None
            message = _format_errors(
                exc, merged, agent_sources, where, ("agent",), f" (in condition {name!r})"
            )
            raise ConfigError(message) from None


class _NotApplying(Exception):
    """The only errors of a grid point are unknown keys that the sweep set: drop them."""

    def __init__(self, keys: frozenset[str]) -> None:
        super().__init__(", ".join(sorted(keys)))
        self.keys = keys


def load_experiment(
    path: str | Path,
    overrides: Sequence[str] = (),
    *,
    registry: Registry | None = None,
) -> ResolvedExperiment:
    """Load, merge, override and validate an experiment file."""
    path = Path(path)
    data, sources = _load_with_extends(path)
    for assignment in overrides:
        data = apply_override(data, sources, assignment)
    return resolve(data, sources, origin=str(path), path=path, registry=registry)


def config_hash(data: Any) -> str:
    """A short stable hash of JSON-able data (used to name shared feature sets)."""
    blob = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def dump_yaml(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False)
