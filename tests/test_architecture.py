"""The architecture stays honest: the core never imports a plugin; a plugin imports only the
core's public API (``sopta``, ``sopta.testing``), never another plugin or ``sopta._private``."""

from __future__ import annotations

import ast
from pathlib import Path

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
