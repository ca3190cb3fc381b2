"""The command line: exit codes, located errors, no tracebacks, JSON outputs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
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
  causal_map: null  # fake_plugin has none (plugins: refuses a left-out default silently)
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


def test_bench_json_without_a_name_lists_the_benchmarks_as_json() -> None:
    result = sopta("bench", "--json")
    assert result.returncode == 0, result.stderr
    listing = json.loads(result.stdout)["benchmarks"]
    assert "agent" in {entry["name"] for entry in listing}
    assert all(entry["description"] and entry["distribution"] for entry in listing)


def test_unknown_benchmark_lists_the_known_ones() -> None:
    result = sopta("bench", "nope")
    assert result.returncode == 2
    assert "unknown benchmark 'nope'; known:" in result.stderr and "agent" in result.stderr


def test_compare_of_a_one_run_experiment_says_n_a(tmp_path: Path, good: Path) -> None:
    out = tmp_path / "one"
    result = sopta("run", str(good), "runs=1", "--out", str(out), "--quiet")
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["conditions"]["default"]["final_return"]["se"] is None  # the one rule: null
    table = sopta("compare", str(out))
    assert table.returncode == 0, table.stderr
    assert "n/a" in table.stdout and "Traceback" not in table.stderr
    data = json.loads(sopta("compare", str(out), "--json").stdout)
    assert data["conditions"][0]["se"] is None and data["conditions"][0]["ci95"] == [None, None]


def test_run_help_shows_examples_overrides_and_the_installed_runners() -> None:
    result = sopta("run", "--help")
    assert result.returncode == 0, result.stderr
    text = result.stdout
    assert "examples:" in text and "sopta run configs/paper.yaml runs=2 episodes=20" in text
    assert "parsed as YAML" in text and "replaces that whole section" in text
    installed = ", ".join(
        json.loads(
            subprocess.run(
                [sys.executable, "-c", _RUNNERS], capture_output=True, text=True, check=True
            ).stdout
        )
    )
    assert f"(installed: {installed})" in " ".join(text.split())


_RUNNERS = "import json, sopta; print(json.dumps(list(sopta.get_registry().components('runner'))))"


def test_workers_works_with_local_and_says_why_not_elsewhere(tmp_path: Path, good: Path) -> None:
    out = tmp_path / "w"
    result = sopta("run", str(good), "--workers", "1", "--out", str(out), "--quiet")
    assert result.returncode == 0, result.stderr
    config = tmp_path / "ray.yaml"
    config.write_text(f"extends: {ROOT / 'configs' / 'paper.yaml'}\nrunner: {{type: ray}}\n")
    refused = sopta("run", str(config), "--workers", "2", "--out", str(tmp_path / "r"))
    assert refused.returncode == 2
    assert "--workers 2: the 'ray' runner has no 'workers' setting" in refused.stderr
    assert "runner.local_num_cpus" in refused.stderr and "Traceback" not in refused.stderr


def test_plugins_json_into_a_closed_pipe_is_quiet() -> None:
    env = {**os.environ, "PYTHONPATH": str(TESTS)}
    result = subprocess.run(
        f"'{SOPTA}' plugins --json | head -1",
        shell=True,
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert result.stdout == "[\n"
    assert result.stderr == "", result.stderr


WARNING_PLUGIN = """
import warnings
from typing import Literal
import sopta
from sopta.testing import FakeExplorer

class Config(sopta.ComponentConfig):
    type: Literal["warning_explorer"] = "warning_explorer"

class Warns(FakeExplorer):
    def explore(self, world, learner, rng):
        warnings.warn("explored too little", UserWarning, stacklevel=2)
        return super().explore(world, learner, rng)

@sopta.hookimpl
def sopta_explorers():
    return [sopta.ComponentSpec("warning_explorer", lambda c, x: Warns(), Config, "warns")]
"""


def test_warnings_point_at_the_users_config_not_framework_lines(tmp_path: Path) -> None:
    (tmp_path / "warning_plugin.py").write_text(WARNING_PLUGIN)
    config = tmp_path / "warns.yaml"
    config.write_text(
        f"extends: {ROOT / 'configs' / 'paper.yaml'}\n"
        "plugins: [laser_maze, gng, control_laws, sarsa_lambda, local_runner, causal_map,"
        " warning_plugin]\n"
        "runs: 2\nepisodes: 1\nevaluation: {greedy: false}\n"
        "agent:\n  explorer: {type: warning_explorer}\n"
        "conditions: {primitive: {agent.actions.type: primitive}}\n"
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    for workers in ("1", "2"):  # in this process, and in spawned worker processes
        result = subprocess.run(
            [SOPTA, "run", str(config), "--workers", workers, "--out", str(tmp_path / workers)],
            capture_output=True,
            text=True,
            env=env,
            check=False,
        )
        assert result.returncode == 0, result.stderr
        assert f"sopta: warning: {config}: explored too little [UserWarning]" in result.stderr
        assert "framework/sopta" not in result.stderr and ".py:" not in result.stderr


def test_docs_generation_is_not_a_user_command_and_writes_only_where_told(
    tmp_path: Path,
) -> None:
    assert sopta("docs").returncode == 2  # argparse: invalid choice
    missing = subprocess.run(
        [sys.executable, "-m", "sopta._config.reference"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert missing.returncode == 2 and "path" in missing.stderr
    assert list(tmp_path.iterdir()) == []
    target = tmp_path / "sub" / "configuration.md"
    done = subprocess.run(
        [sys.executable, "-m", "sopta._config.reference", str(target)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert [p.name for p in tmp_path.rglob("*") if p.is_file()] == ["configuration.md"]


def test_plugins_list_names_the_file_and_says_built_ins_must_be_listed(tmp_path: Path) -> None:
    config = tmp_path / "mine.yaml"
    config.write_text(f"extends: {ROOT / 'configs' / 'paper.yaml'}\nplugins: [qnet]\n")
    result = sopta("validate", str(config))
    assert result.returncode == 2
    # every left-out plugin the config needs, at once, each with where it is needed
    text = " ".join(result.stderr.split())
    assert f"{config}:2: plugins: [qnet] leaves out 7 plugin(s) this config needs: " in text
    for plugin in ("laser_maze", "random_walk", "gng", "control_laws", "sarsa_lambda"):
        assert f"{plugin}: " in text
    assert f"world 'laser_maze' ({ROOT / 'configs' / 'paper.yaml'}:" in text  # where the type is
    assert "local_runner: runner 'local'" in text
    assert "causal_map: causal_map 'transition_counts'" in text  # the default, not dropped
    assert (
        "plugins: [qnet, laser_maze, random_walk, gng, sarsa_lambda, control_laws, local_runner, "
        "causal_map]" in text
    )


def test_a_plugins_list_that_leaves_out_the_causal_map_is_refused_not_silent(
    tmp_path: Path,
) -> None:
    """plugins: without causal_map used to set agent.causal_map to null in silence (and
    `sopta map` failed later); now the config says it (or lists the plugin)."""
    listed = "laser_maze, random_walk, gng, control_laws, sarsa_lambda, local_runner"
    config = tmp_path / "mine.yaml"
    config.write_text(f"extends: {ROOT / 'configs' / 'paper.yaml'}\nplugins: [{listed}]\n")
    result = sopta("validate", str(config))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "leaves out 1 plugin(s) this config needs: causal_map:" in " ".join(
        result.stderr.split()
    )
    config.write_text(
        f"extends: {ROOT / 'configs' / 'paper.yaml'}\nplugins: [{listed}]\n"
        "agent: {causal_map: null}\n"
    )
    assert sopta("validate", str(config)).returncode == 0


NO_LOADER_PLUGIN = """
from typing import Literal
import sopta
from sopta.testing import FakeFeatureLearner, FakeWorld

class Config(sopta.ComponentConfig):
    type: Literal["no_loader"] = "no_loader"

@sopta.hookimpl
def sopta_feature_learners():
    return [sopta.ComponentSpec(
        "no_loader", lambda c, x: FakeFeatureLearner.for_world(FakeWorld()), Config, "no load=")]
"""


def test_validate_catches_a_feature_learner_without_a_loader(tmp_path: Path) -> None:
    (tmp_path / "no_loader_plugin.py").write_text(NO_LOADER_PLUGIN)
    config = tmp_path / "c.yaml"
    config.write_text(
        GOOD.replace("[fake_plugin]", "[fake_plugin, no_loader_plugin]")
        .replace("type: fixed_prototypes", "type: no_loader")
        .replace("    units: 4\n", "")
    )
    env = {**os.environ, "PYTHONPATH": f"{TESTS}{os.pathsep}{tmp_path}"}
    result = subprocess.run(
        [SOPTA, "validate", str(config)], capture_output=True, text=True, env=env, check=False
    )
    assert result.returncode == 2
    assert (
        f"{config}:9: agent.feature_learner.type: feature learner 'no_loader' cannot be used"
        in (result.stderr)
    )
    assert "has no load=" in result.stderr


CLASH_PLUGIN = """
from typing import Literal
import sopta

class Config(sopta.ComponentConfig):
    type: Literal["gng"] = "gng"

@sopta.hookimpl
def sopta_feature_learners():
    return [sopta.ComponentSpec("gng", lambda c, x: None, Config, "another gng")]
"""


def test_a_duplicate_name_leaves_every_other_command_working(tmp_path: Path) -> None:
    info = tmp_path / "clash_dist-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: clash-dist\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[sopta.plugins]\nclash = clash_module\n")
    (tmp_path / "clash_module.py").write_text(CLASH_PLUGIN)
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([SOPTA, *args], capture_output=True, text=True, env=env, check=False)

    listed = run("plugins", "--json")
    assert listed.returncode == 0, listed.stderr
    gng = [r for r in json.loads(listed.stdout) if r["name"] == "gng"]
    assert sorted(r["provider"] for r in gng) == ["clash-dist", "sopta"]
    assert all("is provided twice" in r["conflict"] for r in gng)
    table = run("plugins")
    assert table.returncode == 0 and "provided twice" in table.stdout
    paper = run("validate", str(ROOT / "configs" / "paper.yaml"))
    assert paper.returncode == 2 and "feature_learner 'gng' is provided twice" in paper.stderr
    som = run(
        "validate", str(ROOT / "configs" / "paper.yaml"), "--set", "agent.feature_learner.type=som"
    )
    assert som.returncode == 0, som.stderr


def test_bench_json_reports_the_spread_and_the_machine_load() -> None:
    result = sopta("bench", "sarsa", "--quick", "--json")
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert {"before", "after"} <= set(data["machine"])
    assert data["machine"]["before"]["cores"] >= 1 and "load_1m" in data["machine"]["before"]
    for record in data["records"]:
        low, high = record["spread"]
        assert low <= record["value"] <= high and record["repeats"] >= 1


def _summary(directory: Path, name: str, finals: list[float]) -> Path:
    """A results directory's summary.json as the summary writes it (what compare reads)."""
    directory.mkdir()
    mean = float(np.mean(finals))
    entry = {
        "runs": len(finals),
        "final_return": {"mean": mean, "se": 1.0, "ci95": [mean - 1, mean + 1]},
        "final_returns": finals,
        "final_goal_share": 0.0,
        "greedy": {"reached_goal": None, "decisions_to_goal": None, "steps_to_goal": None},
    }
    summary = {"experiment": name, "wall_s": 1.0, "conditions": {"options": entry}}
    (directory / "summary.json").write_text(json.dumps(summary))
    return directory


def test_compare_labels_experiments_of_one_name_by_directory(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """Two experiments called "sopta": each keeps its own runs (5 against 2, 10 pairs), labelled
    by its directory; the names that do not collide keep the experiment's name."""
    from sopta._cli.main import main

    a = _summary(tmp_path / "a", "sopta", [1.0, 2.0, 3.0, 4.0, 5.0])
    b = _summary(tmp_path / "b", "sopta", [2.5, 3.5])
    c = _summary(tmp_path / "c", "paper", [0.0, 0.5, 1.0, 1.5, 2.0])
    assert main(["compare", str(a), str(b), str(c), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    labels = [row["condition"] for row in data["conditions"]]
    assert labels == [f"{a}/options", f"{b}/options", "paper/options"]
    first = data["probability_of_improvement"][0]
    assert (first["a"], first["b"]) == (f"{a}/options", f"{b}/options")
    assert first["p"] == pytest.approx(5 / 10)  # 3, 4, 4, 5, 5 beat 2.5 or 3.5: 5 of 10 pairs
    assert "rests on 2 independent unit(s)" in first["warning"]
    assert main(["compare", str(a), str(a)]) == 2
    assert "given more than once" in capsys.readouterr().err


def test_runner_overrides_apply_to_the_runner_the_command_line_picked() -> None:
    """`sopta run ... --runner ray runner.local_num_cpus=1` keeps the setting, and the ray
    runner's model validates it as it does with `runner.type=ray`."""
    from sopta import ConfigError, SoptaError
    from sopta._cli.commands import runner_overrides
    from sopta._config.models import load_experiment

    paper = ROOT / "configs" / "paper.yaml"
    picked = load_experiment(paper, runner_overrides("ray", ["runner.local_num_cpus=1"]))
    assert picked.config.runner.type == "ray" and picked.config.runner.local_num_cpus == 1
    with pytest.raises(ConfigError, match="num_cpus"):
        load_experiment(paper, runner_overrides("ray", ["runner.num_cpus=-1"]))
    with pytest.raises(SoptaError, match="name different runners"):
        runner_overrides("ray", ["runner.type=local"])
    assert runner_overrides(None, ["runs=2"]) == ["runs=2"]


def test_a_run_without_a_terminal_prints_a_line_per_finished_job(
    tmp_path: Path, good: Path
) -> None:
    """CI and nohup have no TTY: no live display, but one line per finished feature set and
    run, so that a long run is not silent; --quiet silences them."""
    result = sopta("run", str(good), "--out", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.startswith("sopta: [")]
    assert len(lines) == 4  # 2 feature sets, 2 runs
    assert "sopta: [4/4] default run" in lines[-1] and "done" in lines[-1]
    assert sum("feature set" in line for line in lines) == 2
    quiet = sopta("run", str(good), "--out", str(tmp_path / "quiet"), "--quiet")
    assert quiet.returncode == 0 and "sopta: [" not in quiet.stderr


def test_tables_never_cut_a_name_on_a_narrow_terminal() -> None:
    """`sopta plugins` on a 60-column terminal: every component name whole (a user copies it
    into a config), the descriptions give way."""
    env = {**os.environ, "PYTHONPATH": str(TESTS), "COLUMNS": "60"}
    result = subprocess.run(
        [SOPTA, "plugins"], capture_output=True, text=True, env=env, check=False
    )
    assert result.returncode == 0, result.stderr
    for name in ("trajectory_following", "learned_hill_climbing", "transition_counts"):
        assert name in result.stdout, result.stdout
    assert "feature_learner" in result.stdout and "laser_ma…" not in result.stdout


@pytest.mark.parametrize("command", ["validate", "schema", "compare", "map"])
def test_every_command_explains_itself_with_an_example(command: str) -> None:
    result = sopta(command, "--help")
    assert result.returncode == 0, result.stderr
    description = result.stdout.split("\n\n")[1]
    assert len(description.split()) >= 25, description  # more than a one-line help
    assert "example" in result.stdout and f"sopta {command} " in result.stdout.split("example")[1]
