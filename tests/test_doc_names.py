"""The names the docs quote are the names the shipped configs produce: option names
(``tf-<action>-then-<law>``) as the config they are written beside builds them, grid condition
names as the shipped grid names them, and the sweep snippets of the README and docs/configs.md
as configs/ablations/feature_grid.yaml has it."""

from __future__ import annotations

import re
from functools import cache
from pathlib import Path

import pytest
import yaml

from sopta._config.models import load_experiment
from sopta._experiment.assembly import Assembler

REPO = Path(__file__).resolve().parents[1]
CONFIGS = sorted([*REPO.glob("configs/*.yaml"), *REPO.glob("configs/ablations/*.yaml")])
DOCS = sorted([REPO / "README.md", *REPO.glob("docs/*.md")])
GENERATED = {REPO / "docs" / "configuration.md"}
#: an option name, as a whole word (``tf-left-...`` abbreviations and ``<action>`` placeholders
#: are not names)
OPTION = re.compile(r"(?<![\w<-])tf-[a-z]+-then-[a-z_]+(?:-then-[a-z_]+)*(?![\w.>-])")
#: a grid condition's name, as a whole code span: a feature-learner point with its values
GRID_NAME = re.compile(r"`((?:[a-z]+-)?(?:gng|som)(?:_[a-z_]+-[0-9a-z]+)+)`")
CONFIG_NAMED = re.compile(r"configs/(?:ablations/)?[a-z_]+\.yaml|\b(?:sopta|paper)\.yaml")
#: how far above a name the config it is written beside may be named
NEAR = 25


@cache
def _produced(config: Path) -> tuple[frozenset[str], frozenset[str]]:
    """(option names, condition names) of a shipped config."""
    experiment = load_experiment(config)
    options: set[str] = set()
    for agent in experiment.conditions.values():
        assembler = Assembler(agent, experiment.registry, experiment.config_dir)
        options.update(option.name for option in assembler.options(assembler.world()))
    return frozenset(options), frozenset(experiment.conditions)


def _config_of(name: str) -> Path:
    path = REPO / name if name.startswith("configs/") else REPO / "configs" / name
    return path


def _every_option() -> set[str]:
    return {name for config in CONFIGS for name in _produced(config)[0]}


@pytest.mark.parametrize("doc", [d for d in DOCS if d not in GENERATED], ids=lambda p: p.name)
def test_option_names_in_the_docs_are_built_by_the_config_beside_them(doc: Path) -> None:
    lines = doc.read_text(encoding="utf-8").splitlines()
    wrong = []
    for number, line in enumerate(lines):
        for match in OPTION.finditer(line):
            name = match.group(0)
            beside = None
            for above in range(number, max(-1, number - NEAR), -1):
                named = CONFIG_NAMED.findall(lines[above])
                if named:
                    beside = _config_of(named[-1])
                    break
            if beside is not None and beside.is_file():
                known = _produced(beside)[0]
                if name not in known:
                    where = f"{doc.name}:{number + 1}"
                    wrong.append(f"{where}: {name} ({beside.name} builds {sorted(known)})")
            elif name not in _every_option():
                wrong.append(f"{doc.name}:{number + 1}: {name} (no shipped config builds it)")
    assert not wrong, "\n".join(wrong)


def test_grid_names_in_the_docs_are_the_shipped_grids() -> None:
    conditions = {name for config in CONFIGS for name in _produced(config)[1]}
    # a grid point's own name, and the names it has crossed with a base condition
    points = conditions | {name.split("-", 1)[1] for name in conditions if "-" in name}
    wrong = []
    for doc in [*DOCS, *CONFIGS]:
        for number, line in enumerate(doc.read_text(encoding="utf-8").splitlines()):
            for name in GRID_NAME.findall(line):
                if name not in points:
                    wrong.append(f"{doc.name}:{number + 1}: {name}")
    assert not wrong, "\n".join(wrong)


def _shipped_sweep() -> dict:  # type: ignore[type-arg]
    text = (REPO / "configs" / "ablations" / "feature_grid.yaml").read_text(encoding="utf-8")
    return dict(yaml.safe_load(text)["sweep"])


def test_the_sweep_snippets_are_the_shipped_grid() -> None:
    configs_md = (REPO / "docs" / "configs.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```yaml\n(.*?)```", configs_md, flags=re.S)
    snippet = next(yaml.safe_load(b) for b in blocks if "sweep:" in b and "extends:" in b)
    assert snippet["sweep"] == _shipped_sweep()
    readme = " ".join((REPO / "README.md").read_text(encoding="utf-8").split())
    inline = re.search(r"`sweep: (\{.*?\})`", readme)
    assert inline is not None
    assert yaml.safe_load(inline.group(1)) == _shipped_sweep()


RUN_WITH_CONDITIONS = re.compile(
    r"sopta run ((?:configs/)?[\w/.-]+\.yaml)[^`|\n]*?--conditions ([\w,-]+)"
)
#: placeholders the docs write for a condition a table row names
PLACEHOLDERS = {"ROW", "C", "NAME", "A", "B", "a", "b"}


def test_the_conditions_a_doc_command_runs_are_its_configs() -> None:
    """``sopta run CONFIG ... --conditions A,B`` in the docs names conditions CONFIG has."""
    wrong, checked = [], 0
    for doc in [d for d in DOCS if d not in GENERATED]:
        for number, line in enumerate(doc.read_text(encoding="utf-8").splitlines()):
            for config_name, names in RUN_WITH_CONDITIONS.findall(line):
                config = REPO / config_name
                if not config.is_file() or "sweep=" in line:
                    continue
                checked += 1
                known = _produced(config)[1]
                for name in names.split(","):
                    if name not in known and name not in PLACEHOLDERS:
                        wrong.append(f"{doc.name}:{number + 1}: {name} ({config_name})")
    assert checked >= 10  # the docs' commands were found
    assert not wrong, "\n".join(wrong)
