"""Docs that are generated or promised stay true: the configuration reference, the README's
commands and CI."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import sopta
from sopta._config.reference import configuration_markdown

ROOT = Path(__file__).resolve().parents[1]


def test_configuration_reference_is_up_to_date() -> None:
    current = (ROOT / "docs" / "configuration.md").read_text(encoding="utf-8")
    assert current == configuration_markdown(), (
        "docs/configuration.md is stale: run "
        "`python -m sopta._config.reference docs/configuration.md`"
    )


def _bash_blocks(text: str) -> list[str]:
    return [b.strip() for b in re.findall(r"```bash\n(.*?)```", text, flags=re.S)]


def test_readme_has_install_test_and_main_job_commands_and_ci_runs_them() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    install, test, main_job, sopta_example = _bash_blocks(readme)
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert install in ci and test in ci
    assert ci.index(install) < ci.index(test)
    assert main_job == ".venv/bin/sopta run configs/paper.yaml"
    assert sopta_example == ".venv/bin/sopta run configs/sopta.yaml"


def test_docs_links_in_readme_exist() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for link in re.findall(r"\]\((docs/[^)]+)\)", readme):
        assert (ROOT / link).is_file(), link


def _public_api_rows() -> list[str]:
    guide = (ROOT / "docs" / "plugins.md").read_text(encoding="utf-8")
    section = guide.split("\n## The public API\n", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"^\| `([A-Za-z_]+)` \|", section, flags=re.M)


def test_every_public_name_is_documented_once_in_the_plugin_guide() -> None:
    rows = _public_api_rows()
    assert sorted(rows) == sorted(sopta.__all__), "docs/plugins.md, 'The public API'"
    assert len(rows) == len(set(rows)), "a name is documented twice"


#: ``sopta.<word>`` spans that are not attributes: the entry-point group and config file names
_NOT_ATTRIBUTES = {"plugins", "yaml"}


def _missing_public_names(text: str) -> list[str]:
    """Every ``sopta.X`` (or ``sopta.module.X``) in a code span of ``text`` that does not exist."""
    missing = []
    for span in re.findall(r"`([^`\n]+)`", text):
        for match in re.finditer(r"(?<![\w.])sopta((?:\.[A-Za-z_]\w*)+)", span):
            parts = match.group(1)[1:].split(".")
            if parts[0] in _NOT_ATTRIBUTES or parts[0].startswith("_"):
                continue
            owner: object = sopta
            for i, part in enumerate(parts):
                if hasattr(owner, part):
                    owner = getattr(owner, part)
                    continue
                try:
                    owner = importlib.import_module("sopta." + ".".join(parts[: i + 1]))
                except ImportError:
                    missing.append("sopta" + match.group(1))
                    break
    return missing


def test_the_docs_name_no_public_sopta_name_that_does_not_exist() -> None:
    problems = []
    for page in [*sorted((ROOT / "docs").glob("*.md")), ROOT / "README.md"]:
        text = page.read_text(encoding="utf-8")
        problems += [f"{page.name}: {name}" for name in _missing_public_names(text)]
    assert problems == []


def test_the_missing_name_check_catches_a_class_that_does_not_exist() -> None:
    text = "`sopta.World`, `sopta.testing.check_world`, `sopta.NoSuchPlanner`, `sopta.yaml`"
    assert _missing_public_names(text) == ["sopta.NoSuchPlanner"]


def test_no_doc_rests_on_evidence_outside_the_repository() -> None:
    """A number or a finding in the docs comes from a command in this repository: nothing
    rests on scripts that a reader cannot rerun."""
    outside = re.compile(r"scratch script|not in this repository", flags=re.I)
    offending = [
        f"{path.relative_to(ROOT)}:{number}: {line.strip()}"
        for path in sorted((ROOT / "docs").glob("*.md"))
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if outside.search(line)
    ]
    assert not offending, "\n".join(offending)


def test_the_configuration_reference_never_cuts_a_description() -> None:
    """Each component's config docstring appears with its first paragraph whole, not its first
    source line cut mid-sentence."""
    from sopta._config.reference import first_paragraph
    from sopta._config.registry import get_registry

    reference = (ROOT / "docs" / "configuration.md").read_text(encoding="utf-8")
    registry = get_registry()
    checked = 0
    for kind in ("world", "explorer", "feature_learner", "control_law", "learner"):
        for component in registry.components(kind).values():
            if component.provider.distribution != "sopta":
                continue
            paragraph = first_paragraph(component.spec.config_model.__doc__)
            if paragraph and paragraph != component.spec.description:
                assert paragraph in reference, paragraph
                checked += 1
    assert checked >= 3
    assert first_paragraph("One line\n    wrapped here.\n\n    More.") == "One line wrapped here."


def test_the_configuration_reference_covers_every_kind_of_component() -> None:
    # every kind the registry knows has its section, with every built-in component of it
    import sopta
    from sopta._config.reference import builtin_registry

    reference = configuration_markdown()
    registry = builtin_registry()
    for kind in sopta.get_registry().kinds():
        components = registry.components(kind)
        assert components, kind
        for name in components:
            assert f"### `{name}`" in reference, (kind, name)
