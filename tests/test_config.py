"""Experiment configs: merging, extends, conditions, overrides and located errors."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import pytest
from pydantic import Field, ValidationError

import fake_plugin
import sopta
from sopta._config.models import build_models, load_experiment

BASE = """\
name: demo
runs: 2
episodes: 3
agent:
  world: {type: corridor, length: 6}
  explorer: {type: fake_explorer}
  feature_learner:
    type: fixed_prototypes
    units: 4
  actions: {type: options}
  learner: {type: fake_learner}
conditions:
  primitive: {agent.actions.type: primitive}
  options: {}
"""


@pytest.fixture
def registry() -> sopta.Registry:
    return fake_plugin.registry()


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def load(path: Path, registry: sopta.Registry, *overrides: str):  # type: ignore[no-untyped-def]
    return load_experiment(path, overrides, registry=registry)


def error(path: Path, registry: sopta.Registry, *overrides: str) -> str:
    with pytest.raises(sopta.ConfigError) as info:
        load(path, registry, *overrides)
    return str(info.value)


def test_conditions_are_overrides_of_the_base_agent(
    tmp_path: Path, registry: sopta.Registry
) -> None:
    exp = load(write(tmp_path, "x.yaml", BASE), registry)
    assert list(exp.conditions) == ["primitive", "options"]
    assert exp.conditions["primitive"].actions.type == "primitive"
    options = exp.conditions["options"].actions
    assert [law.type for law in options.laws] == ["trajectory_following", "hill_climbing"]
    assert exp.conditions["options"].world.length == 6
    assert exp.config.runs == 2 and exp.name == "demo"


def test_no_conditions_means_one_default_condition(
    tmp_path: Path, registry: sopta.Registry
) -> None:
    text = BASE.split("conditions:")[0]
    exp = load(write(tmp_path, "x.yaml", text), registry)
    assert list(exp.conditions) == ["default"]


def test_command_line_overrides_are_validated(tmp_path: Path, registry: sopta.Registry) -> None:
    path = write(tmp_path, "x.yaml", BASE)
    exp = load(path, registry, "episodes=7", "agent.feature_learner.units=9")
    assert exp.config.episodes == 7
    assert exp.conditions["options"].feature_learner.units == 9
    message = error(path, registry, "agent.feature_learner.units=-1")
    assert message == (
        "<command line 'agent.feature_learner.units=-1'>: agent.feature_learner.units: "
        "Input should be greater than 0"
    )


def test_switching_type_replaces_the_section(tmp_path: Path, registry: sopta.Registry) -> None:
    path = write(tmp_path, "x.yaml", BASE)
    exp = load(path, registry, "agent.feature_learner.type=other_features")
    assert exp.conditions["options"].feature_learner.model_dump() == {
        "type": "other_features",
        "rows": 3,
    }


def test_extends_states_only_what_differs(tmp_path: Path, registry: sopta.Registry) -> None:
    write(tmp_path, "base.yaml", BASE)
    child = write(
        tmp_path,
        "child.yaml",
        "extends: base.yaml\nname: child\nagent:\n  feature_learner: {units: 2}\n",
    )
    exp = load(child, registry)
    assert exp.name == "child" and exp.config.runs == 2
    assert exp.conditions["primitive"].feature_learner.units == 2
    assert exp.conditions["primitive"].actions.type == "primitive"


def test_an_extends_cycle_is_reported(tmp_path: Path, registry: sopta.Registry) -> None:
    write(tmp_path, "a.yaml", "extends: b.yaml\n")
    write(tmp_path, "b.yaml", "extends: a.yaml\n")
    assert "'extends' cycle" in error(tmp_path / "a.yaml", registry)


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (
            ("units: 4", "units: 0"),
            "x.yaml:9: agent.feature_learner.units: Input should be greater than 0",
        ),
        (("units: 4", "unitz: 4"), "x.yaml:9: agent.feature_learner.unitz: unknown key"),
        (
            ("type: fixed_prototypes", "type: kohonen"),
            "x.yaml:8: agent.feature_learner.type: unknown feature_learner type 'kohonen'; "
            "known: fixed_prototypes, other_features",
        ),
        (("runs: 2", "runs: two"), "x.yaml:2: runs: expected an integer, got the string 'two'"),
        (("name: demo", "name: demo\nbogus: 1"), "x.yaml:2: bogus: unknown key"),
        (
            ("primitive: {agent.actions.type: primitive}", "primitive: {agent.actions.type: prim}"),
            "x.yaml:13: agent.actions.type: unknown type 'prim'",
        ),
        (
            ("  options: {}", "  options: {runs: 3}"),
            "x.yaml:14: conditions.options: a condition may only override keys under 'agent'",
        ),
        (("length: 6", "length: 6, length: 7"), "duplicate key 'length'"),
        (("agent:", "agent: [oops"), "x.yaml:5: YAML syntax error"),
    ],
)
def test_errors_point_at_file_line_and_dotted_path(
    tmp_path: Path, registry: sopta.Registry, edit: tuple[str, str], expected: str
) -> None:
    path = write(tmp_path, "x.yaml", BASE.replace(*edit))
    message = error(path, registry)
    assert expected.replace("x.yaml", str(path)) in message


def test_condition_errors_name_the_condition(tmp_path: Path, registry: sopta.Registry) -> None:
    text = BASE.replace("  options: {}", "  options: {agent.learner.action: -2}")
    message = error(write(tmp_path, "x.yaml", text), registry)
    assert message.endswith(
        ":14: agent.learner.action: Input should be greater than or equal to 0 "
        "(in condition 'options')"
    )


def test_a_missing_file_is_reported(tmp_path: Path, registry: sopta.Registry) -> None:
    assert error(tmp_path / "nope.yaml", registry).endswith("nope.yaml: no such config file")


def test_yaml_is_loaded_safely(tmp_path: Path, registry: sopta.Registry) -> None:
    text = BASE.replace("name: demo", "name: !!python/object/apply:os.system ['echo hi']")
    assert "YAML syntax error" in error(write(tmp_path, "x.yaml", text), registry)


def test_the_schema_is_assembled_from_the_plugins(registry: sopta.Registry) -> None:
    schema = build_models(registry).experiment.model_json_schema()
    text = str(schema)
    assert "fixed_prototypes" in text and "other_features" in text and "corridor" in text


# -- every config model: finite floats, strict scalars (issue 12, item 5) ----------------------
class Pose(sopta.ConfigModel):
    """A nested section: subclasses sopta.ConfigModel to get the same rules."""

    x: float


class ThirdPartyConfig(sopta.ComponentConfig):
    """What a plugin author writes: nothing about NaN or strictness."""

    type: Literal["third_party"] = "third_party"
    rate: float = Field(0.5, gt=0.0)
    steps: int = Field(10, ge=1)
    enabled: bool = True
    limit: float | None = None
    sizes: tuple[int, ...] = (4, 4)
    unbounded: float = Field(1.0, allow_inf_nan=True)
    pose: Pose = Field(default_factory=lambda: Pose(x=0.0))


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"rate": float("nan")}, "Input should be a finite number"),
        ({"rate": float("inf")}, "Input should be a finite number"),
        ({"limit": -float("inf")}, "Input should be a finite number"),
        ({"pose": {"x": float("nan")}}, "Input should be a finite number"),
        ({"steps": True}, "Input should be a valid integer"),
        ({"steps": "3"}, "Input should be a valid integer"),
        ({"steps": 3.0}, "Input should be a valid integer"),
        ({"rate": "0.5"}, "Input should be a valid number"),
        ({"rate": True}, "Input should be a valid number"),
        ({"enabled": 1}, "Input should be a valid boolean"),
        ({"enabled": "yes"}, "Input should be a valid boolean"),
    ],
)
def test_a_plugins_config_refuses_non_finite_and_loose_values(
    values: dict[str, object], message: str
) -> None:
    with pytest.raises(ValidationError, match=message):
        ThirdPartyConfig.model_validate(values)


def test_a_plugins_config_keeps_what_is_valid() -> None:
    config = ThirdPartyConfig.model_validate(
        {"rate": 2, "steps": 3, "sizes": [1, 2], "unbounded": float("inf"), "pose": {"x": 1}}
    )
    assert config.rate == 2.0 and isinstance(config.rate, float)
    assert config.sizes == (1, 2)  # lists still make tuples (YAML has no tuples)
    assert config.unbounded == float("inf")  # a field may opt in to infinity
    # a dumped config validates again (what workers do with the job's agent)
    assert ThirdPartyConfig.model_validate(config.model_dump(mode="json")) == config


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (("runs: 2", "runs: true"), "x.yaml:2: runs: expected an integer, got the boolean true"),
        (("episodes: 3", "episodes: 3.0"), "x.yaml:3: episodes: expected an integer, got float"),
        (
            ("length: 6", "length: '6'"),
            "x.yaml:5: agent.world.length: expected an integer, got the string '6' (write the "
            "number without quotes)",
        ),
        (
            ("learner: {type: fake_learner}", "learner: {type: fake_learner, action: false}"),
            "agent.learner.action: expected an integer, got the boolean false",
        ),
    ],
)
def test_strict_values_are_reported_at_their_line(
    tmp_path: Path, registry: sopta.Registry, edit: tuple[str, str], expected: str
) -> None:
    message = error(write(tmp_path, "x.yaml", BASE.replace(*edit)), registry)
    assert expected.replace("x.yaml", str(tmp_path / "x.yaml")) in message


def test_core_sections_refuse_non_finite_values(tmp_path: Path) -> None:
    from sopta._config.models import EvaluationConfig

    assert issubclass(EvaluationConfig, sopta.ConfigModel)
    with pytest.raises(ValidationError, match="valid integer"):
        EvaluationConfig(final_window=True)  # type: ignore[arg-type]


def test_a_condition_set_to_null_is_left_out(tmp_path: Path) -> None:
    base = tmp_path / "base.yaml"
    base.write_text(
        "agent:\n  world: {type: laser_maze}\n  explorer: {type: random_walk}\n"
        "  feature_learner: {type: gng}\n  actions: {type: options}\n"
        "  learner: {type: sarsa_lambda}\n"
        "conditions:\n  primitive: {agent.actions: {type: primitive}}\n  options: {}\n"
    )
    child = tmp_path / "child.yaml"
    child.write_text("extends: base.yaml\nconditions:\n  primitive: null\n  fast: {}\n")
    assert list(load_experiment(child).conditions) == ["options", "fast"]


# -- the default high-level action comes from the control-law plugins ------------------------
class _WallConfig(sopta.ComponentConfig):
    type: Literal["wall_following"] = "wall_following"


class _StopConfig(sopta.ComponentConfig):
    type: Literal["stop"] = "stop"


class _OwnLaws:
    """Laws of a third party: not the paper's names, one marked as the default, one not."""

    @sopta.hookimpl
    def sopta_control_laws(self) -> list[sopta.ComponentSpec]:
        return [
            sopta.ComponentSpec(
                "wall_following",
                lambda c, x: None,
                _WallConfig,
                "wall",
                default_order=0,
                short_name="wf",
            ),
            sopta.ComponentSpec("stop", lambda c, x: None, _StopConfig, "stop"),
        ]


def _laws_only(*plugins: tuple[object, str]) -> sopta.Registry:
    registry = sopta.Registry()
    for plugin, name in plugins:
        registry.register(plugin, name=name)
    return registry


def test_the_default_laws_are_those_the_plugins_mark_not_the_papers_names() -> None:
    options = _options_model(_laws_only((_OwnLaws(), "own")))
    assert [law.type for law in options().laws] == ["wall_following"]
    # the fake plugin's laws carry the paper's names and say they are its default, in order
    options = _options_model(fake_plugin.registry())
    assert [law.type for law in options().laws] == ["trajectory_following", "hill_climbing"]


def _options_model(registry: sopta.Registry) -> type:
    actions = build_models(registry).agent.model_fields["actions"].annotation
    return next(m for m in actions.__args__ if m.model_fields["type"].default == "options")


def test_without_default_laws_an_options_section_must_name_its_laws() -> None:
    class PaperNameNoDefault:
        """A law named like the paper's that does not say it is a default."""

        @sopta.hookimpl
        def sopta_control_laws(self) -> list[sopta.ComponentSpec]:
            return [sopta.ComponentSpec("trajectory_following", lambda c, x: None, _TfConfig, "")]

    options = _options_model(_laws_only((PaperNameNoDefault(), "paper_name")))
    with pytest.raises(ValidationError, match="laws"):
        options.model_validate({"type": "options"})
    named = options.model_validate({"type": "options", "laws": [{"type": "trajectory_following"}]})
    assert [law.type for law in named.laws] == ["trajectory_following"]


class _TfConfig(sopta.ComponentConfig):
    type: Literal["trajectory_following"] = "trajectory_following"


def test_a_default_order_or_short_name_outside_a_control_law_is_refused() -> None:
    class Misplaced:
        @sopta.hookimpl
        def sopta_worlds(self) -> list[sopta.ComponentSpec]:
            return [
                sopta.ComponentSpec("stop", lambda c, x: None, _StopConfig, "", default_order=0)
            ]

    with pytest.raises(sopta.PluginError, match="world 'stop' sets default_order, a control-law"):
        _laws_only((Misplaced(), "misplaced")).components("world")


def test_option_names_use_the_laws_short_names() -> None:
    from sopta._runtime.options import option_names

    names = option_names(["ahead"], ["wall_following", "stop"], {"wall_following": "wf"})
    assert names == ["wf-ahead-then-stop"]


def test_misspelt_keys_and_types_suggest_the_nearest_valid_name() -> None:
    paper = Path(__file__).resolve().parents[1] / "configs" / "paper.yaml"
    with pytest.raises(
        sopta.ConfigError, match=r"agent\.learner\.lamda: unknown key .*did you mean 'lam'"
    ):
        load_experiment(paper, ["agent.learner.lamda=0.9"])
    with pytest.raises(sopta.ConfigError, match=r"did you mean 'sarsa_lambda'\? known: "):
        load_experiment(paper, ["agent.learner.type=sarsa_lamda"])
    # nothing near: the section's keys instead
    with pytest.raises(
        sopta.ConfigError, match=r"agent\.feature_learner\.zzz: .*its keys: .*max_nodes"
    ):
        load_experiment(paper, ["agent.feature_learner.zzz=1"])
    with pytest.raises(
        sopta.ConfigError, match=r"plugin 'lasr_maze' .*did you mean 'laser_maze'\?"
    ):
        load_experiment(paper, ["plugins=[lasr_maze]"])
