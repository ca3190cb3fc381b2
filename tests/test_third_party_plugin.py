"""A third-party distribution with one plugin of every kind, built and installed for real,
works like the built-ins: listed, validated, checked by the conformance kit, run by `sopta run`.

Its files are the ones docs/plugins.md shows, extracted from the page, so the guide is tested
too: every code block with ``file=NAME`` is a file of the distribution (or the experiment),
and every plain ``python`` block runs."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: pytest in a subprocess, without this project's addopts (its -m 'not slow')
PYTEST = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts="]
DOC = ROOT / "docs" / "plugins.md"
DIST = "sopta-gridroom"
COMPONENTS = {
    ("world", "grid_room"),
    ("explorer", "wander"),
    ("feature_learner", "kmeans"),
    ("control_law", "fixed_steps"),
    ("learner", "q_learning"),
    ("runner", "threads"),
    ("causal_map", "transition_log"),
}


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


def snippet(containing: str) -> str:
    """The one python snippet of the guide that contains ``containing``."""
    found = [body for body in doc_blocks()[1] if containing in body]
    assert len(found) == 1, f"{len(found)} snippets of docs/plugins.md contain {containing!r}"
    return found[0]


SITE: dict[str, str] = {}


def _env(**extra: str) -> dict[str, str]:
    """The environment in which the plugin is installed: its own site directory on the path."""
    return {**os.environ, "PYTHONPATH": SITE["path"], **extra}


def _python(code: str, **extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=_env(**extra), check=False
    )


def _sopta(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(Path(sys.executable).with_name("sopta")), *args],
        capture_output=True,
        text=True,
        env=_env(),
        check=False,
    )


@pytest.fixture(scope="module")
def installed_plugin(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """pip-installs the distribution into a directory of its own (``--target``), so that
    parallel test workers never see each other's install and the venv is left untouched."""
    files, _ = doc_blocks()
    project = tmp_path_factory.mktemp("plugin")
    for name, body in files.items():
        target = project / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(body, encoding="utf-8")
    site = tmp_path_factory.mktemp("site")
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run(
        [*pip, "install", "--no-deps", "--no-build-isolation", "--target", str(site), str(project)],
        check=True,
        capture_output=True,
    )
    SITE["path"] = str(site)
    yield project


def test_the_guide_contains_a_complete_plugin_of_every_kind() -> None:
    files, snippets = doc_blocks()
    modules = {"world", "explorer", "features", "control_law", "learner", "runner", "__init__"}
    modules.add("causal_map")
    assert {f"sopta_gridroom/{m}.py" for m in modules} <= set(files)
    assert {"pyproject.toml", "gridroom.yaml"} <= set(files)
    assert len(snippets) == 5, (
        "the testing, Gymnasium, initiation-rule or tracker examples are missing"
    )
    text = DOC.read_text(encoding="utf-8")
    headings = ("A world", "An explorer", "A feature learner", "A control law", "A learner")
    for heading in (*headings, "A runner", "A causal map"):
        assert f"## {heading}\n" in text
    # every abstract method of every interface is in the guide's tables
    import sopta

    interfaces = (sopta.World, sopta.Explorer, sopta.FeatureLearner, sopta.ControlLaw)
    others = (sopta.Learner, sopta.Runner, sopta.Sensor, sopta.CausalMap, sopta.InitiationRule)
    for interface in (*interfaces, *others):
        for method in sorted(getattr(interface, "__abstractmethods__", ())):
            assert f"`{method}" in text, f"{interface.__name__}.{method} is not documented"


def test_the_components_appear_in_sopta_plugins(installed_plugin: Path) -> None:
    result = _sopta("plugins", "--json")
    assert result.returncode == 0, result.stderr
    rows = [r for r in json.loads(result.stdout) if r["provider"] == DIST]
    assert {(r["kind"], r["name"]) for r in rows} == COMPONENTS
    for row in rows:
        assert row["version"] == "0.1.0" and row["plugin"] == "gridroom"
        assert row["conflict"] is None and row["description"]


def test_every_component_passes_the_conformance_kit(installed_plugin: Path) -> None:
    result = _python(snippet("check_world("))
    assert result.returncode == 0, result.stderr


def test_the_guides_pytest_file_gives_one_passing_test_per_check(installed_plugin: Path) -> None:
    test_file = installed_plugin / "tests" / "test_conformance.py"
    result = subprocess.run(
        [*PYTEST, "-rs", str(test_file)],
        capture_output=True,
        text=True,
        env=_env(),
        cwd=installed_plugin,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    counts = dict(
        (word, int(n)) for n, word in re.findall(r"(\d+) (passed|skipped|failed)", result.stdout)
    )
    # one test per check of the seven interfaces; only the world's render check is skipped
    # (it applies with render=True), the rest pass
    from sopta.testing import conformance_checks

    kinds = ("world", "explorer", "feature_learner", "control_law", "learner", "runner")
    checks = sum(len(conformance_checks(k, print).checks) for k in (*kinds, "causal_map"))
    # the grid room renders no PNG here, draws no map, has no inverse actions and no movable
    # goal: those world checks are skipped, each saying why
    skipped = (
        "check_world_render: render=False",
        "check_world_draw: World.draw(ax) is not implemented",
        "check_world_inverse_action_undoes: World.inverse_action gives None",
        "check_world_goal: the world names no goal region",
        # and none of its components has a compiled episode form (sopta.compiled)
        "check_world_compiled_form_agrees: GridRoom has no compiled form",
        "check_feature_learner_compiled_form_agrees: OnlineKMeans has no compiled form",
        "check_control_law_compiled_form_agrees: FixedSteps has no compiled form",
        "check_learner_compiled_form_agrees: SMDPQLearning has no compiled form",
    )
    assert counts == {"passed": checks - len(skipped), "skipped": len(skipped)}, result.stdout
    for why in skipped:
        assert f"-{why}" in result.stdout, why


def test_the_episode_loop_example_runs(installed_plugin: Path) -> None:
    result = _python(snippet("greedy = sopta.run_episode(agent, rng, learn=False)"))
    assert result.returncode == 0, result.stderr


def test_the_world_is_a_gymnasium_env_that_passes_check_env(installed_plugin: Path) -> None:
    pytest.importorskip("gymnasium")
    result = _python(snippet("check_env("))
    assert result.returncode == 0, result.stderr


def test_an_initiation_rule_of_ones_own_shapes_the_choice(installed_plugin: Path) -> None:
    # the guide's rule: the option that just ran is not offered next (the snippet asserts it)
    result = _python(snippet("class NoRepeat(sopta.InitiationRule)"))
    assert result.returncode == 0, result.stderr


def test_the_experiment_validates_runs_and_bad_values_are_located(
    installed_plugin: Path, tmp_path: Path
) -> None:
    files, _ = doc_blocks()
    config = tmp_path / "gridroom.yaml"
    config.write_text(files["gridroom.yaml"], encoding="utf-8")
    result = _sopta("validate", str(config))
    assert result.returncode == 0, result.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text(files["gridroom.yaml"].replace("n: 2}", "n: 0}"), encoding="utf-8")
    result = _sopta("validate", str(bad))
    assert result.returncode == 2
    assert f"{bad}:13: agent.actions.laws.0.n: Input should be greater than 0" in result.stderr
    out = tmp_path / "out"
    run = _sopta("run", str(config), "--out", str(out), "--quiet")
    assert run.returncode == 0, run.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["conditions"]) == {"primitive", "options"}
    assert all(c["runs"] == 2 and c["episodes"] == 20 for c in summary["conditions"].values())


def test_disabling_autoload_hides_the_plugin(installed_plugin: Path) -> None:
    code = (
        "import sopta, json; r = sopta.Registry.load();"
        "print(json.dumps(sorted(r.components('control_law'))))"
    )
    result = _python(code, SOPTA_DISABLE_PLUGIN_AUTOLOAD="1")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == []
    explicit = _python(
        "import sopta; r = sopta.Registry.load(['gridroom']);"
        "print(sorted(r.components('control_law')))",
        SOPTA_DISABLE_PLUGIN_AUTOLOAD="1",
    )
    assert explicit.stdout.strip() == "['fixed_steps']", explicit.stderr


def test_the_guides_q_learning_bootstraps_over_the_offered_options_only() -> None:
    """The guide's learner: after an option, the target is R + gamma^k max over the options
    that the next state offers, not over all (an option ruled out there cannot be taken)."""
    import numpy as np

    import sopta

    namespace: dict[str, object] = {"__name__": "guide_learner"}
    exec(doc_blocks()[0]["sopta_gridroom/learner.py"], namespace)
    learner = namespace["SMDPQLearning"](2, 2, alpha=1.0, gamma=1.0, epsilon=0.0, seed=0)  # type: ignore[operator]
    learner.q[1] = [100.0, 5.0]  # option 0 is worth 100 in state 1, but state 1 rules it out
    offered = np.array([False, True])
    learner.begin_episode(sopta.State(0, np.zeros(0), None))
    learner.step(1.0, 1, sopta.State(1, np.zeros(0), offered))
    assert learner.q[0, learner.q[0].argmax()] == 1.0 + 5.0
    learner.end_episode(1.0, 1, sopta.State(1, np.zeros(0), offered), terminated=False)
    assert learner.q[1].tolist() == [100.0, 6.0]


def test_the_guides_tracker_example_defines_a_tracker_and_its_hook(installed_plugin: Path) -> None:
    code = snippet("class PrintTracker(Tracker)") + (
        "\nfrom sopta.tracking import Tracker\n"
        "[spec] = sopta_trackers()\n"
        "assert isinstance(spec.factory(PrintConfig(), sopta.BuildContext()), Tracker)\n"
    )
    result = _python(code)
    assert result.returncode == 0, result.stderr
