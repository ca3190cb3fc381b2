"""The command line: exit codes, located errors, no tracebacks, JSON outputs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOPTA = str(Path(sys.executable).with_name("sopta"))
TESTS = Path(__file__).resolve().parent

GOOD = """\
name: cli-demo
plugins: [fake_plugin]
runs: 2
episodes: 3
agent:
  world: {type: corridor}
  explorer: {type: fake_explorer}
  feature_learner:
    type: fixed_prototypes
    units: 4
  actions: {type: options}
  learner: {type: fake_learner}
"""


def sopta(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(TESTS)}
    return subprocess.run(
        [SOPTA, *args], capture_output=True, text=True, cwd=cwd, env=env, check=False
    )


@pytest.fixture
def good(tmp_path: Path) -> Path:
    path = tmp_path / "good.yaml"
    path.write_text(GOOD, encoding="utf-8")
    return path


def test_validate_accepts_a_good_config(good: Path) -> None:
    result = sopta("validate", str(good))
    assert result.returncode == 0, result.stderr
    assert "ok (experiment 'cli-demo'; conditions: default)" in result.stdout


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ("type: fixed_prototypes", "type: kohonen", ":9: agent.feature_learner.type: unknown"),
        ("units: 4", "units: -4", ":10: agent.feature_learner.units: Input should be greater"),
        ("units: 4", "unit: 4", ":10: agent.feature_learner.unit: unknown key"),
        ("runs: 2", "runs: [2", ":4: YAML syntax error"),
    ],
)
def test_bad_configs_exit_non_zero_with_file_and_line(
    tmp_path: Path, old: str, new: str, expected: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(GOOD.replace(old, new), encoding="utf-8")
    for command in (["validate", str(path)], ["run", str(path), "--out", str(tmp_path / "o")]):
        result = sopta(*command)
        assert result.returncode == 2
        assert f"{path}{expected}" in result.stderr
        assert "Traceback" not in result.stderr + result.stdout
    assert not (tmp_path / "o").exists()


def test_a_missing_file_exits_non_zero(tmp_path: Path) -> None:
    result = sopta("validate", str(tmp_path / "missing.yaml"))
    assert result.returncode == 2
    assert "missing.yaml: no such config file" in result.stderr
    assert "Traceback" not in result.stderr
    result = sopta("run", str(tmp_path / "missing.yaml"))
    assert result.returncode == 2 and "no such config file" in result.stderr


def test_validate_reports_every_file_and_fails_if_any_is_bad(tmp_path: Path, good: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(GOOD.replace("runs: 2", "runs: 0"), encoding="utf-8")
    result = sopta("validate", str(good), str(bad))
    assert result.returncode == 2
    assert "good.yaml: ok" in result.stdout
    assert "bad.yaml:3: runs: Input should be greater than 0" in result.stderr


def test_overrides_are_validated_like_the_file(tmp_path: Path, good: Path) -> None:
    result = sopta("run", str(good), "episodes=0", "--out", str(tmp_path / "o"))
    assert result.returncode == 2
    assert "<command line 'episodes=0'>: episodes: Input should be greater than 0" in result.stderr


def test_run_prints_a_summary_and_refuses_a_used_directory(tmp_path: Path, good: Path) -> None:
    out = tmp_path / "out"
    result = sopta("run", str(good), "--out", str(out), "--quiet")
    assert result.returncode == 0, result.stderr
    assert "experiment cli-demo" in result.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["conditions"]["default"]["runs"] == 2
    again = sopta("run", str(good), "--out", str(out))
    assert again.returncode == 2 and "is not empty" in again.stderr
    resumed = sopta("run", str(good), "--out", str(out), "--resume", "--quiet")
    assert resumed.returncode == 0, resumed.stderr
    compare = sopta("compare", str(out), "--json")
    assert compare.returncode == 0, compare.stderr
    assert json.loads(compare.stdout)["conditions"][0]["condition"] == "default"
    plot = sopta("plot", str(out))
    assert plot.returncode == 0, plot.stderr
    assert "figure4_learning_curves.png" in plot.stdout


def test_run_conditions_runs_a_subset_with_the_same_numbers(tmp_path: Path, good: Path) -> None:
    text = good.read_text() + (
        "conditions:\n  small: {agent.feature_learner.units: 3}\n  default: {}\n"
        "  large: {agent.feature_learner.units: 6}\n"
    )
    good.write_text(text, encoding="utf-8")
    whole, part = tmp_path / "whole", tmp_path / "part"
    assert sopta("run", str(good), "--out", str(whole), "--quiet").returncode == 0
    result = sopta("run", str(good), "--out", str(part), "--quiet", "--conditions", "large,small")
    assert result.returncode == 0, result.stderr
    summary = json.loads((part / "summary.json").read_text())
    assert list(summary["conditions"]) == ["large", "small"]
    for name in ("large", "small"):
        for run in (0, 1):
            log = f"conditions/{name}/run-{run}/episodes.csv"
            ret = [line.split(",")[1] for line in (part / log).read_text().splitlines()]
            assert ret == [line.split(",")[1] for line in (whole / log).read_text().splitlines()]
    unknown = sopta("run", str(good), "--out", str(tmp_path / "x"), "--conditions", "huge")
    assert unknown.returncode == 2 and "unknown condition(s) huge" in unknown.stderr


def test_plugins_json_lists_records_with_the_documented_fields() -> None:
    result = sopta("plugins", "--json")
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)
    assert rows, "no components registered"
    for row in rows:
        assert {"kind", "name", "provider", "version", "description"} <= set(row)
    assert ("benchmark", "agent") in {(r["kind"], r["name"]) for r in rows}


def test_schema_is_json_schema() -> None:
    result = sopta("schema")
    assert result.returncode == 0, result.stderr
    schema = json.loads(result.stdout)
    assert schema["title"] == "ExperimentConfig"
    assert {"runs", "episodes", "agent", "conditions"} <= set(schema["properties"])


def test_unknown_benchmark_lists_the_known_ones() -> None:
    result = sopta("bench", "nope")
    assert result.returncode == 2
    assert "unknown benchmark 'nope'; known:" in result.stderr and "agent" in result.stderr
