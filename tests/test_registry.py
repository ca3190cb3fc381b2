"""The registry: validation of records, duplicates, broken plugins, explicit plugin lists."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Literal

import pytest

import fake_plugin
import sopta


class _GngLike(sopta.ComponentConfig):
    type: Literal["fixed_prototypes"] = "fixed_prototypes"


class _Clash:
    @sopta.hookimpl
    def sopta_feature_learners(self) -> list[sopta.ComponentSpec]:
        return [sopta.ComponentSpec("fixed_prototypes", lambda c, x: None, _GngLike, "clash")]


def test_components_are_listed_per_kind_with_provider() -> None:
    registry = fake_plugin.registry()
    assert list(registry.components("feature_learner")) == ["fixed_prototypes", "other_features"]
    rows = registry.describe()
    world = next(r for r in rows if r["kind"] == "world")
    assert world == {
        "kind": "world",
        "name": "corridor",
        "provider": world["provider"],
        "version": "?",
        "plugin": "fake",
        "description": "a corridor",
        "conflict": None,
    }


def test_a_duplicate_name_is_a_conflict_that_names_both_and_spares_the_rest() -> None:
    registry = fake_plugin.registry()
    registry.register(_Clash(), name="clash")
    with pytest.warns(RuntimeWarning, match="'fixed_prototypes' is provided twice"):
        usable = registry.components("feature_learner")
    assert list(usable) == ["other_features"]  # the other names keep working
    assert registry.get("world", "corridor").name == "corridor"
    with pytest.raises(sopta.PluginError) as info:
        registry.get("feature_learner", "fixed_prototypes")
    message = str(info.value)
    assert "'fixed_prototypes' is provided twice" in message
    assert "plugin 'fake'" in message and "plugin 'clash'" in message
    assert "uninstall one of them, or list only one in the config's plugins: [...]" in message
    rows = [r for r in registry.describe() if r["name"] == "fixed_prototypes"]
    assert sorted(r["plugin"] for r in rows) == ["clash", "fake"]
    assert all(r["conflict"] == message for r in rows)
    assert [c.name for c in registry.conflicts()] == ["fixed_prototypes"]


def test_registering_the_same_plugin_name_twice_is_refused() -> None:
    registry = fake_plugin.registry()
    with pytest.raises(sopta.PluginError, match="two plugins are registered as 'fake'"):
        registry.register(_Clash(), name="fake")


@pytest.mark.parametrize(
    ("name", "literal", "match"),
    [
        ("Bad-Name", "Bad-Name", "must match"),
        ("good", "other", "needs a field"),
    ],
)
def test_invalid_records_are_refused_with_the_provider(name: str, literal: str, match: str) -> None:
    model = type(
        "M",
        (sopta.ComponentConfig,),
        {"__annotations__": {"type": Literal[literal]}, "type": literal},  # type: ignore[valid-type]
    )

    class Bad:
        @sopta.hookimpl
        def sopta_worlds(self) -> list[sopta.ComponentSpec]:
            return [sopta.ComponentSpec(name, lambda c, x: None, model, "bad")]

    registry = sopta.Registry()
    registry.register(Bad(), name="bad")
    with pytest.raises(sopta.PluginError, match=match) as info:
        registry.components("world")
    assert "plugin 'bad'" in str(info.value)


def test_a_hook_returning_garbage_is_refused() -> None:
    class Garbage:
        @sopta.hookimpl
        def sopta_learners(self) -> object:
            return "not a list"

    registry = sopta.Registry()
    registry.register(Garbage(), name="garbage")
    with pytest.raises(sopta.PluginError, match="must return a list"):
        registry.components("learner")


def test_unknown_names_list_the_known_ones() -> None:
    registry = fake_plugin.registry()
    with pytest.raises(
        sopta.PluginError,
        match="unknown feature_learner type 'nope'; known: fixed_prototypes, other_features",
    ):
        registry.get("feature_learner", "nope")


def _fake_distribution(root: Path, body: str) -> None:
    """An installed distribution on a path: a dist-info with an entry point and a module."""
    info = root / "broken_dist-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-dist\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[sopta.plugins]\nbroken = broken_module\n")
    (root / "broken_module.py").write_text(textwrap.dedent(body))


def test_a_plugin_that_fails_to_import_warns_and_the_rest_work(tmp_path: Path) -> None:
    _fake_distribution(tmp_path, "raise ImportError('needs a missing library')\n")
    code = textwrap.dedent(
        """
        import json, warnings
        import sopta
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            registry = sopta.Registry.load()
        print(json.dumps({
            "warnings": [str(w.message) for w in caught],
            "failures": registry.failures,
            "plugins": registry.plugin_names,
        }))
        """
    )
    env = {"PYTHONPATH": str(tmp_path), "PATH": ""}
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=False
    )
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert any("'broken' (broken-dist 1.0) failed to import" in w for w in data["warnings"])
    assert "broken" in data["failures"] and "broken" not in data["plugins"]
    assert "sopta" in data["plugins"]
    # the unknown-type message then mentions the broken plugin
    code2 = (
        "import sopta, warnings; warnings.simplefilter('ignore'); r = sopta.Registry.load();\n"
        "try:\n r.get('world', 'missing')\nexcept sopta.PluginError as e: print(e)"
    )
    result = subprocess.run(
        [sys.executable, "-c", code2], capture_output=True, text=True, env=env, check=False
    )
    assert "plugins that failed to load" in result.stdout and "broken" in result.stdout


def test_an_explicit_plugin_list_loads_only_those_and_fails_loudly(tmp_path: Path) -> None:
    _fake_distribution(tmp_path, "raise ImportError('needs a missing library')\n")
    code = textwrap.dedent(
        """
        import sopta
        try:
            sopta.Registry.load(["broken"])
        except sopta.PluginError as e:
            print("ERR", e)
        try:
            sopta.Registry.load(["no_such_plugin"])
        except sopta.PluginError as e:
            print("ERR", e)
        print(sopta.Registry.load([]).plugin_names)
        """
    )
    result = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(tmp_path)},
        check=False,
    )
    lines = result.stdout.splitlines()
    assert lines[0].startswith("ERR plugin 'broken' (broken-dist 1.0) failed to import")
    assert lines[1].startswith("ERR plugin 'no_such_plugin' is neither an installed sopta plugin")
    assert lines[2] == "[]"  # not even the core's benchmarks: they are a plugin too


def test_build_constructs_from_config() -> None:
    registry = fake_plugin.registry()
    world = registry.build("world", fake_plugin.WorldConfig(length=4))
    assert isinstance(world, sopta.World) and world.length == 4  # type: ignore[attr-defined]


def test_a_hook_that_raises_is_reported_and_skipped() -> None:
    class Raising:
        @sopta.hookimpl
        def sopta_learners(self) -> list[sopta.ComponentSpec]:
            raise RuntimeError("boom")

    registry = fake_plugin.registry()
    registry.register(Raising(), name="raising")
    with pytest.warns(RuntimeWarning, match="hook sopta_learners raised RuntimeError: boom"):
        learners = registry.components("learner")
    assert list(learners) == ["fake_learner"]
    assert "raising.sopta_learners" in registry.failures


class _Typo:
    @sopta.hookimpl
    def sopta_feature_learner(self) -> list[sopta.ComponentSpec]:  # the hook is ..._learners
        return []


class _Undecorated:
    def sopta_worlds(self) -> list[sopta.ComponentSpec]:
        return []


class _NearMissUndecorated:
    def sopta_control_law(self) -> list[sopta.ComponentSpec]:
        return []


class _Helper:
    @sopta.hookimpl
    def sopta_worlds(self) -> list[sopta.ComponentSpec]:
        return []

    def sopta_version_banner(self) -> str:  # not a hook and no near miss: left alone
        return "x"


@pytest.mark.parametrize(
    ("plugin", "expected"),
    [
        (
            _Typo(),
            "sopta_feature_learner is not a sopta hook, so sopta would never call it; "
            "did you mean sopta_feature_learners?",
        ),
        (_Undecorated(), "sopta_worlds is not decorated with @sopta.hookimpl"),
        (_NearMissUndecorated(), "did you mean sopta_control_laws?"),
    ],
)
def test_a_hook_that_would_be_silently_ignored_is_refused(plugin: object, expected: str) -> None:
    registry = sopta.Registry()
    with pytest.raises(sopta.PluginError, match=re.escape(expected)) as info:
        registry.register(plugin, name="typo")
    assert "plugin 'typo'" in str(info.value)
    assert "typo" not in registry.plugin_names


def test_a_function_that_merely_starts_with_sopta_is_not_a_hook() -> None:
    registry = sopta.Registry()
    registry.register(_Helper(), name="helper")
    assert registry.plugin_names == ["helper"]


def test_an_installed_plugin_with_a_typo_is_reported_and_the_rest_work(tmp_path: Path) -> None:
    _fake_distribution(
        tmp_path,
        """
        import sopta

        @sopta.hookimpl
        def sopta_feature_learner():
            return []
        """,
    )
    code = (
        "import warnings, sopta\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always'); r = sopta.Registry.load()\n"
        "print(r.failures['broken']); print('gng' in r.components('feature_learner'))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(tmp_path)},
        check=False,
    )
    assert result.returncode == 0, result.stderr
    failure, rest_work = result.stdout.splitlines()
    assert "did you mean sopta_feature_learners?" in failure
    assert rest_work == "True"
