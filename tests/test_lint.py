"""ruff and mypy are part of the test command: the sources stay clean."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, check=False
    )


def test_ruff_check_is_clean() -> None:
    result = _run("ruff", "check", "framework", "plugins", "tests")
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_format_is_clean() -> None:
    result = _run("ruff", "format", "--check", "framework", "plugins", "tests")
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_is_clean() -> None:
    result = _run("mypy")
    assert result.returncode == 0, result.stdout + result.stderr


#: clocks a test could time itself with (time.monotonic(), perf_counter(), ...)
CLOCKS = frozenset(
    {
        "monotonic",
        "monotonic_ns",
        "perf_counter",
        "perf_counter_ns",
        "process_time",
        "process_time_ns",
        "thread_time",
        "thread_time_ns",
        "time_ns",
    }
)
#: names, attributes and keys that hold a measured duration
DURATIONS = frozenset({"wall_s", "elapsed", "fit_wall_s"})


def _reads_a_clock(node: ast.AST, timed: set[str]) -> bool:
    """Whether ``node`` reads a clock, a measured duration, or a name computed from one."""
    for sub in ast.walk(node):
        if isinstance(sub, ast.Call):
            func = sub.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name in CLOCKS:
                return True
            # time.time() and datetime.now(): the wall clock
            owner = getattr(func, "value", None)
            if name == "time" and isinstance(owner, ast.Name) and owner.id == "time":
                return True
            if name in ("now", "utcnow"):
                return True
        if isinstance(sub, ast.Name) and (sub.id in timed or sub.id in DURATIONS):
            return True
        if isinstance(sub, ast.Attribute) and sub.attr in DURATIONS:
            return True
        if isinstance(sub, ast.Constant) and sub.value in DURATIONS:
            return True
    return False


def timing_asserts(source: str) -> list[int]:
    """Lines of the asserts in ``source`` that put an upper limit on a time: a comparison
    ``t < c`` / ``t <= c`` (or ``c > t`` / ``c >= t``) whose ``t`` reads a clock, holds a
    measured duration, or was computed from one (``started = time.monotonic()`` ...
    ``assert time.monotonic() - started < 30``, or through a variable in between)."""
    tree = ast.parse(source)
    timed: set[str] = set()
    assignments = [n for n in ast.walk(tree) if isinstance(n, (ast.Assign, ast.AnnAssign))]
    for _ in range(len(assignments) + 1):  # names computed from clocks, to a fixed point
        before = len(timed)
        for node in assignments:
            value = node.value
            if value is not None and _reads_a_clock(value, timed):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                timed.update(t.id for t in targets if isinstance(t, ast.Name))
        if len(timed) == before:
            break
    lines = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Assert):
            continue
        for compare in (n for n in ast.walk(node.test) if isinstance(n, ast.Compare)):
            operands = [compare.left, *compare.comparators]
            for op, left, right in zip(compare.ops, operands[:-1], operands[1:], strict=True):
                if (isinstance(op, (ast.Lt, ast.LtE)) and _reads_a_clock(left, timed)) or (
                    isinstance(op, (ast.Gt, ast.GtE)) and _reads_a_clock(right, timed)
                ):
                    lines.append(node.lineno)
    return sorted(set(lines))


def test_no_test_asserts_a_wall_clock_time() -> None:
    """Speed is measured with `sopta bench` against a baseline of the same run, never by a
    test: a time limit in a test passes or fails with the machine and its load."""
    offending = [
        f"{path.relative_to(ROOT)}:{number}: {path.read_text().splitlines()[number - 1].strip()}"
        for path in sorted((ROOT / "tests").glob("*.py"))
        for number in timing_asserts(path.read_text())
    ]
    assert not offending, "\n".join(offending)


@pytest.mark.parametrize(
    "source",
    [
        "started = time.monotonic()\nassert time.monotonic() - started < 30\n",
        "t0 = perf_counter()\nrun()\ntook = perf_counter() - t0\nassert took <= 2.0\n",
        "start = time.time()\nassert 5 > time.time() - start\n",
        "assert summary['wall_s'] < 60\n",
        "assert result.elapsed < 1\n",
        "assert (\n    time.process_time()\n    < 3\n)\n",
    ],
)
def test_the_guard_catches_a_time_limit(source: str) -> None:
    assert timing_asserts(source), source


@pytest.mark.parametrize(
    "source",
    [
        "assert summary['wall_s'] > 0\n",  # a time was measured: no limit
        "deadline = time.monotonic() + 5\nwhile time.monotonic() < deadline:\n    pass\n",
        "assert len(rows) < 30\n",
    ],
)
def test_the_guard_lets_other_comparisons_be(source: str) -> None:
    assert not timing_asserts(source), source


def test_the_test_command_runs_on_every_core() -> None:
    """README's `.venv/bin/python -m pytest` distributes the tests over all cores."""
    import shlex
    import tomllib

    import xdist  # noqa: F401  (a dev dependency)

    options = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    words = shlex.split(options["addopts"])
    assert "-n" in words and words[words.index("-n") + 1] == "auto", options["addopts"]
