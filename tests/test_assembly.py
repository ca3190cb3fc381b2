"""One assembly path: a run builds each component once per job, and the preflight of ``sopta
run`` and ``sopta validate`` builds each distinct section once, through the same code
(``sopta._experiment.assembly.Assembler``).

The components are the real built-ins under counted names (tests/counting_plugin.py), over a
real small run with the serial local runner (every job in this process, so the counts see
every construction).
"""

from __future__ import annotations

from pathlib import Path

import pytest

import counting_plugin
import sopta
from sopta._config.models import load_experiment
from sopta._experiment.driver import run_experiment
from sopta._experiment.preflight import check_experiment

CONFIG = """\
name: counted
plugins: [laser_maze, random_walk, gng, control_laws, sarsa_lambda, local_runner, causal_map,
          counting_plugin]
runs: 2
episodes: 2
runner: {type: local, workers: 1}
evaluation: {final_window: 1, greedy: true}
agent:
  world: {type: counted_laser_maze, map: tmaze, max_steps: 60}
  explorer: {type: counted_random_walk, steps: 300}
  feature_learner: {type: counted_gng, max_nodes: 6, insertion_interval: 50}
  actions:
    type: options
    laws: [{type: counted_trajectory_following}, {type: counted_hill_climbing}]
  learner: {type: counted_sarsa_lambda}
  causal_map: {type: counted_transition_counts}
conditions:
  primitive: {agent.actions: {type: primitive}}
  options: {}
"""


def _experiment(tmp_path: Path, text: str = CONFIG):  # type: ignore[no-untyped-def]
    path = tmp_path / "counted.yaml"
    path.write_text(text.replace("map: tmaze", f"map: {_maps()}/tmaze.yaml"), encoding="utf-8")
    return load_experiment(path)


def _maps() -> Path:
    return Path(__file__).resolve().parents[1] / "configs" / "maps"


def test_preflight_builds_each_distinct_section_once(tmp_path: Path) -> None:
    """Both conditions share the world, explorer, feature learner, learner and causal map:
    the preflight builds each once, and each control law once (not once more per option)."""
    experiment = _experiment(tmp_path)
    counting_plugin.BUILT.clear()
    check_experiment(experiment)
    assert dict(counting_plugin.BUILT) == {
        ("world", "laser_maze"): 1,
        ("explorer", "random_walk"): 1,
        ("feature_learner", "gng"): 1,
        ("control_law", "trajectory_following"): 1,
        ("control_law", "hill_climbing"): 1,
        ("learner", "sarsa_lambda"): 1,
        ("causal_map", "transition_counts"): 1,
    }


def test_a_run_builds_each_component_once_per_job(tmp_path: Path) -> None:
    """2 runs x 2 conditions sharing their features: 2 feature jobs (a world, an explorer,
    a feature learner each: the world the walk explored is the one the features are probed
    in; and each control law of the feature set once, to fit those that learn from the walk)
    and 4 task jobs (a world, a learner, a causal map each; the options condition's 4 options
    hold their own laws), beside the preflight's one of each; and the run's figures
    draw the world the two conditions share once."""
    experiment = _experiment(tmp_path)
    counting_plugin.BUILT.clear()
    summary = run_experiment(experiment, tmp_path / "out", quiet=True)
    assert set(summary["conditions"]) == {"primitive", "options"}
    runs, conditions, feature_jobs, options = 2, 2, 2, 4
    task_jobs = runs * conditions
    built = counting_plugin.BUILT
    assert built[("world", "laser_maze")] == 1 + feature_jobs + task_jobs + 1
    assert built[("explorer", "random_walk")] == 1 + feature_jobs
    assert built[("feature_learner", "gng")] == 1 + feature_jobs
    assert built[("learner", "sarsa_lambda")] == 1 + task_jobs
    assert built[("causal_map", "transition_counts")] == 1 + task_jobs
    for law in ("trajectory_following", "hill_climbing"):
        assert built[("control_law", law)] == 1 + feature_jobs + runs * options
    assert len(built) == 7  # nothing else is built


def test_the_options_env_assembles_through_the_same_path(tmp_path: Path) -> None:
    """The env learns its run's features as a feature job does and builds its agent as a
    task job does: one world for the walk, one for the task, nothing else twice."""
    pytest.importorskip("gymnasium")
    from sopta.envs import OptionsEnv

    path = tmp_path / "counted.yaml"
    _experiment(tmp_path)  # writes the file
    counting_plugin.BUILT.clear()
    env = OptionsEnv(path, condition="options")
    assert env.action_space.n == 4
    built = counting_plugin.BUILT
    assert built[("world", "laser_maze")] == 2
    assert built[("explorer", "random_walk")] == 1
    assert built[("feature_learner", "gng")] == 1
    assert built[("learner", "sarsa_lambda")] == 1


def test_an_assembly_error_names_the_key_in_the_file(tmp_path: Path) -> None:
    """The run's own construction refuses a start pose inside a wall, located at its key:
    the preflight and the env report the same line."""
    text = CONFIG.replace("max_steps: 60}", "max_steps: 60, start: {x: 5.0, y: 50.0}}")
    experiment = _experiment(tmp_path, text)
    with pytest.raises(sopta.ConfigError, match=r"counted\.yaml:\d+: agent\.world"):
        check_experiment(experiment)
    pytest.importorskip("gymnasium")
    from sopta.envs import OptionsEnv

    with pytest.raises(sopta.ConfigError, match=r"counted\.yaml:\d+: agent\.world"):
        OptionsEnv(tmp_path / "counted.yaml", condition="options")
