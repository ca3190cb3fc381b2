"""The architecture stays honest: the core never imports a plugin; a plugin imports only the
core's public API (``sopta`` and its public submodules ``sopta.kernels``, ``sopta.jobs``,
``sopta.bench``, ``sopta.testing``, ``sopta.envs``), never another plugin or ``sopta._private``,
nor a name that moved out of ``sopta``'s top level; and the core's modules import each other
without a cycle."""

from __future__ import annotations

import ast
import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest

import sopta

ROOT = Path(__file__).resolve().parents[1]


def violations(framework: Path, plugins: Path) -> list[str]:
    """Every forbidden import under the two source roots, as 'file:line: why'."""
    problems: list[str] = []
    for path in sorted(framework.rglob("*.py")):
        for line, module in _imports_in(framework, path.relative_to(framework)):
            if module.split(".")[0] == "sopta_plugins" or module.endswith(".sopta_plugins"):
                problems.append(f"{path}:{line}: the core imports a plugin ({module})")
    for path in sorted(plugins.rglob("*.py")):
        rel = path.relative_to(plugins)
        if len(rel.parts) < 2:
            continue  # sopta_plugins/__init__.py
        own = rel.parts[1].removesuffix(".py")
        for line, module in _imports_in(plugins, rel):
            top = module.split(".")
            if top[0] == "sopta_plugins" and len(top) > 1 and top[1] != own:
                problems.append(f"{path}:{line}: plugin {own!r} imports another plugin ({module})")
            if top[0] == "sopta" and len(top) > 1 and top[1].startswith("_"):
                problems.append(
                    f"{path}:{line}: plugin {own!r} imports private core module ({module})"
                )
    return problems


def _imports_in(root: Path, rel: Path) -> list[tuple[int, str]]:
    """Absolute module names imported by ``root/rel``, relative imports resolved."""
    tree = ast.parse((root / rel).read_text(encoding="utf-8"), filename=str(root / rel))
    parts = list(rel.with_suffix("").parts)
    package = parts[:-1]
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                module = ".".join([*base, *(node.module.split(".") if node.module else [])])
            else:
                module = node.module or ""
            if module in (
                "sopta",
                "sopta_plugins",
            ):  # from sopta import _x / from sopta_plugins import p
                found += [(node.lineno, f"{module}.{alias.name}") for alias in node.names]
            else:
                found.append((node.lineno, module))
    return found


def test_the_tree_has_no_forbidden_imports() -> None:
    assert violations(ROOT / "framework", ROOT / "plugins") == []


def test_the_check_catches_each_kind_of_violation(tmp_path: Path) -> None:
    framework = tmp_path / "framework" / "sopta"
    plugins = tmp_path / "plugins" / "sopta_plugins"
    (plugins / "alpha").mkdir(parents=True)
    (plugins / "beta").mkdir(parents=True)
    framework.mkdir(parents=True)
    (framework / "core.py").write_text("import sopta_plugins.alpha\n")
    (plugins / "alpha" / "__init__.py").write_text(
        "from sopta_plugins.beta import thing\n"
        "from ..beta import other\n"
        "from sopta._config import x\n"
        "from sopta import _registry\n"
        "from sopta import World\n"
        "from . import own_module\n"
    )
    (plugins / "beta" / "__init__.py").write_text("import sopta\nimport numpy\n")
    problems = violations(tmp_path / "framework", tmp_path / "plugins")
    text = "\n".join(problems)
    assert "core imports a plugin" in text
    assert text.count("imports another plugin") == 2
    assert text.count("private core module") == 2
    assert len(problems) == 5


def import_graph(package: Path) -> dict[str, set[str]]:
    """Module -> the modules of the same package it imports, counting every import: at module
    level, inside functions and under ``TYPE_CHECKING`` (a lazy or type-only import still ties
    the two modules together)."""
    name = package.name
    modules = {}
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package.parent).with_suffix("")
        modules[".".join(rel.parts).removesuffix(".__init__")] = path
    graph: dict[str, set[str]] = {}
    for module, path in modules.items():
        rel = path.relative_to(package.parent)
        found = {target for _, target in _imports_in(package.parent, rel)}
        # "from sopta._x import y" yields "sopta._x"; "from . import _x" yields "sopta._x"
        targets = {t for t in found if t in modules} | {
            t.rsplit(".", 1)[0] for t in found if t.rsplit(".", 1)[0] in modules
        }
        graph[module] = {t for t in targets if t not in (module, name)}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every group of modules that import each other, directly or through others (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for other in sorted(graph.get(node, ())):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_core_has_no_import_cycle() -> None:
    assert cycles(import_graph(ROOT / "framework" / "sopta")) == []


def test_the_cycle_check_catches_a_lazy_or_type_only_cycle(tmp_path: Path) -> None:
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "_a.py").write_text("from ._b import thing\n")
    (package / "_b.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ._c import other\n"
    )
    (package / "_c.py").write_text("def f():\n    from pkg._a import x\n")
    (package / "_d.py").write_text("from . import _a\n")
    assert cycles(import_graph(package)) == [["pkg._a", "pkg._b", "pkg._c"]]


#: the core's rooms, and the rooms each may import: every room imports only what lies below it
#: (docs/architecture.md draws the same picture). Public modules are rooms of their own.
ROOMS: dict[str, set[str]] = {
    "_base": set(),  # errors, input checks, safe state files, warnings, version
    "figures": set(),  # public: titles that wrap
    "jobs": {"_base"},  # public: runner helpers
    "tracking": set(),  # public: the Tracker interface and the records trackers receive
    "_runtime": {"_base"},  # interfaces, options and their context, causal map, episode loop
    "kernels": {"_base", "_runtime"},  # public: compiled winner search
    "compiled": {"_base", "_runtime"},  # public: the compiled episode path's protocol
    "_config": {"_base", "_runtime"},  # safe YAML, plugin records and hooks, registry, models
    "_analysis": {"_base", "_runtime", "figures"},  # statistics, diagnostics, planning, figures
    "bench": {"_base", "_config", "jobs"},  # public: the benchmark harness
    # driver, jobs, store, the trackers' feed, ...
    "_experiment": {"_base", "_runtime", "_config", "_analysis", "tracking"},
    "_kit": {"_base", "_runtime", "_config", "jobs"},  # conformance checks and fakes
    "_bench": {"_base", "_runtime", "_config", "_experiment", "bench"},  # sopta bench agent
    "_cli": {"_base", "_runtime", "_config", "_analysis", "_experiment", "bench"},  # the verbs
    # Gymnasium envs of any world and of the options (with envs, the only rooms that import
    # gymnasium)
    "_envs": {"_base", "_runtime", "_config", "_experiment"},
    "envs": {"_config", "_envs"},  # public: the envs and their Gymnasium ids
    "testing": {"_base", "_runtime", "_config", "_kit"},  # public: the kit
    "": {"_base", "_runtime", "_config"},  # sopta/__init__.py: the public API
}


def room_of(module: str) -> str:
    """``sopta._runtime.agent`` -> ``_runtime``; ``sopta`` -> ``""``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def room_violations(graph: dict[str, set[str]], rooms: dict[str, set[str]]) -> list[str]:
    """Every module outside a known room, and every import from a room into one it may not
    import, as 'module -> target: why'."""
    problems = [f"{m}: not in any room of the core" for m in graph if room_of(m) not in rooms]
    for module, targets in sorted(graph.items()):
        own = room_of(module)
        for target in sorted(targets):
            other = room_of(target)
            if own in rooms and other != own and other not in rooms[own]:
                problems.append(f"{module} -> {target}: room {own!r} may not import {other!r}")
    return problems


def test_each_room_of_the_core_imports_only_what_lies_below_it() -> None:
    assert room_violations(import_graph(ROOT / "framework" / "sopta"), ROOMS) == []


def test_every_import_inside_the_core_names_a_module_that_exists() -> None:
    # a lazy import of a module that moved fails only when its function runs
    core = ROOT / "framework" / "sopta"
    modules = set(import_graph(core)) | {"sopta"}
    problems = []
    for path in sorted(core.rglob("*.py")):
        rel = path.relative_to(core.parent)
        package = list(rel.with_suffix("").parts)[:-1]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom) or node.module is None:
                continue  # "from . import name" imports a name or a module: checked on use
            if node.level:
                base = package[: len(package) - node.level + 1]
                target = ".".join([*base, *node.module.split(".")])
            elif node.module.split(".")[0] == "sopta":
                target = node.module
            else:
                continue
            if target not in modules:
                problems.append(f"{path}:{node.lineno}: {target}")
    assert problems == []


def test_the_room_check_catches_an_upward_import_and_a_stray_module() -> None:
    graph = {
        "sopta._runtime.agent": {"sopta._config.registry"},  # upwards
        "sopta._config.registry": {"sopta._runtime.interfaces"},  # downwards: fine
        "sopta._stray": set(),
    }
    problems = room_violations(graph, ROOMS)
    assert problems == [
        "sopta._stray: not in any room of the core",
        "sopta._runtime.agent -> sopta._config.registry: room '_runtime' may not import '_config'",
    ]


def test_plugins_use_no_name_that_moved_out_of_the_top_level() -> None:
    moved = set(sopta.MOVED)
    problems = []
    for path in sorted((ROOT / "plugins").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module == "sopta":
                names = [a.name for a in node.names if a.name in moved]
                problems += [f"{path}:{node.lineno}: from sopta import {n}" for n in names]
            elif (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id == "sopta"
                and node.attr in moved
            ):
                problems.append(f"{path}:{node.lineno}: sopta.{node.attr}")
    assert problems == []


def test_names_that_left_the_top_level_say_where_they_went() -> None:
    # a 0.x release keeps no deprecation aliases: the old name fails and names the new home
    for name, home in sopta.MOVED.items():
        assert name not in sopta.__all__
        with pytest.raises(AttributeError, match=re.escape(f"sopta.{name} is no longer public")):
            getattr(sopta, name)
        if home.startswith("sopta."):
            module, attribute = home.rsplit(".", 1)
            assert hasattr(importlib.import_module(module), attribute), home
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        sopta.no_such_name  # noqa: B018


PUBLIC = [
    "Agent",
    "BenchmarkSpec",
    "BoolArray",
    "BuildContext",
    "CausalMap",
    "ComponentConfig",
    "ComponentSpec",
    "ConfigError",
    "ConfigFieldError",
    "ConfigModel",
    "ControlLaw",
    "ControlLawOption",
    "DeadReckoning",
    "EpisodeRecord",
    "ExplorationReport",
    "Explorer",
    "FeatureLearner",
    "FloatArray",
    "InitiationRule",
    "IntArray",
    "LearnedControlLaw",
    "Learner",
    "Option",
    "OptionContext",
    "OptionModel",
    "OptionTransitions",
    "Outcomes",
    "PlaceModel",
    "PluginError",
    "PrimitiveOption",
    "PrimitiveTransitions",
    "Registry",
    "RepeatLimit",
    "Runner",
    "SelfLoopBlocker",
    "Sensor",
    "SoptaError",
    "State",
    "StatePoses",
    "Step",
    "TransitionRecorder",
    "ViewEpisode",
    "World",
    "__version__",
    "arrays_like",
    "atomic_write_bytes",
    "checked_input",
    "checked_samples",
    "get_registry",
    "hookimpl",
    "integrate_motions",
    "load_state",
    "parse_yaml_text",
    "run_episode",
    "save_state",
    "state_int",
]


def test_the_public_surface_is_pinned_and_imports_cleanly() -> None:
    # a new top-level name is a decision: add it here and to docs/plugins.md
    assert sorted(sopta.__all__) == PUBLIC
    for name in sopta.__all__:
        assert hasattr(sopta, name), name
    code = "import sopta, sopta.kernels, sopta.jobs, sopta.bench, sopta.testing, sopta.tracking"
    result = subprocess.run(
        [sys.executable, "-W", "error", "-c", code], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stderr


def test_the_public_submodules_are_reachable_from_the_package_without_an_import() -> None:
    code = (
        "import sys, sopta; assert 'sopta.testing' not in sys.modules;"
        "assert callable(sopta.testing.check_world); assert sopta.kernels.nearest_unit;"
        "assert 'gymnasium' not in sys.modules"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
