"""ruff and mypy are part of the test command: the sources stay clean."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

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


def test_no_test_asserts_a_wall_clock_time() -> None:
    """Speed is measured with `sopta bench` against a baseline of the same run, never by a
    test: a time limit in a test passes or fails with the machine and its load."""
    # an assert that puts an upper limit on a time
    timing = re.compile(r"^\s*assert [^\n]*\b(wall_s|elapsed|perf_counter|time\.time)\b[^\n]*<")
    offending = [
        f"{path.relative_to(ROOT)}:{number}: {line.strip()}"
        for path in sorted((ROOT / "tests").glob("*.py"))
        for number, line in enumerate(path.read_text().splitlines(), 1)
        if timing.search(line)
    ]
    assert not offending, "\n".join(offending)


def test_the_test_command_runs_on_every_core() -> None:
    """README's `.venv/bin/python -m pytest` distributes the tests over all cores."""
    import shlex
    import tomllib

    import xdist  # noqa: F401  (a dev dependency)

    options = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    words = shlex.split(options["addopts"])
    assert "-n" in words and words[words.index("-n") + 1] == "auto", options["addopts"]
