"""A third-party plugin, built and installed as a real distribution, works like a built-in.

The plugin's files are the ones docs/plugins.md shows, extracted from the page, so the guide
is tested too."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "plugins.md"
DIST = "sopta-fixed-steps"


def doc_blocks() -> tuple[dict[str, str], list[str]]:
    """Code blocks of docs/plugins.md: those with ``file=NAME`` by name, and python snippets."""
    text = DOC.read_text(encoding="utf-8")
    files: dict[str, str] = {}
    snippets: list[str] = []
    for info, body in re.findall(r"```([^\n]*)\n(.*?)```", text, flags=re.S):
        match = re.search(r"file=(\S+)", info)
        if match:
            files[match.group(1)] = body
        elif info.strip() == "python":
            snippets.append(body)
    return files, snippets


def _sopta(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(Path(sys.executable).with_name("sopta")), *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        check=False,
    )


@pytest.fixture(scope="module")
def installed_plugin(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    files, _ = doc_blocks()
    project = tmp_path_factory.mktemp("plugin")
    for name, body in files.items():
        if name.endswith(".yaml"):
            continue
        target = project / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(body, encoding="utf-8")
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run(
        [*pip, "install", "--no-deps", "--no-build-isolation", str(project)],
        check=True,
        capture_output=True,
    )
    try:
        yield project
    finally:
        subprocess.run([*pip, "uninstall", "-y", DIST], check=False, capture_output=True)


def test_the_guide_contains_a_complete_plugin() -> None:
    files, snippets = doc_blocks()
    assert {"pyproject.toml", "sopta_fixed_steps/__init__.py", "fixed_steps.yaml"} <= set(files)
    assert snippets, "the testing example is missing"


def test_plugin_appears_in_sopta_plugins(installed_plugin: Path) -> None:
    result = _sopta("plugins", "--json")
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    mine = [r for r in rows if r["name"] == "fixed_steps"]
    assert mine == [
        {
            "kind": "control_law",
            "name": "fixed_steps",
            "provider": DIST,
            "version": "0.1.0",
            "plugin": "fixed_steps",
            "description": "repeat the option's primitive n times",
            "conflict": None,
        }
    ]


def test_yaml_selecting_the_plugin_validates_and_bad_values_are_located(
    installed_plugin: Path, tmp_path: Path
) -> None:
    files, _ = doc_blocks()
    config = files["fixed_steps.yaml"].replace(
        "extends: paper.yaml", f"extends: {ROOT / 'configs' / 'paper.yaml'}"
    )
    good = tmp_path / "fixed_steps.yaml"
    good.write_text(config, encoding="utf-8")
    result = _sopta("validate", str(good))
    assert result.returncode == 0, result.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text(config.replace("n: 10", "n: 0"), encoding="utf-8")
    result = _sopta("validate", str(bad))
    assert result.returncode == 2
    assert f"{bad}:7: agent.actions.laws.0.n: Input should be greater than 0" in result.stderr
    assert "Traceback" not in result.stderr


def test_plugin_component_is_constructed_and_runs(installed_plugin: Path) -> None:
    _, snippets = doc_blocks()
    code = "\n".join(
        [
            "import sopta",
            "registry = sopta.get_registry()",
            "component = registry.get('control_law', 'fixed_steps')",
            "law = registry.build('control_law', component.spec.config_model(n=4))",
            "print(type(law).__name__, law.n)",
            *snippets,
        ]
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "FixedSteps 4"


def test_disabling_autoload_hides_the_plugin(installed_plugin: Path) -> None:
    code = (
        "import sopta, json; r = sopta.Registry.load();"
        "print(json.dumps(sorted(r.components('control_law'))))"
    )
    env = {**__import__("os").environ, "SOPTA_DISABLE_PLUGIN_AUTOLOAD": "1"}
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False, env=env
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == []
    explicit = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sopta; r = sopta.Registry.load(['fixed_steps']);"
            "print(sorted(r.components('control_law')))",
        ],
        capture_output=True,
        text=True,
        check=False,
        env=env,
    )
    assert explicit.stdout.strip() == "['fixed_steps']", explicit.stderr
