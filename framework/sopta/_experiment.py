"""``sopta run``: every condition x every run of an experiment, resumable, on any runner.

Work is split into independent jobs that depend only on the config and a seed:
1. feature jobs: one per (feature set, run) -- explore and train the feature learner, save it;
   conditions whose world, explorer and feature learner are identical share it (the paper used
   the same feature set for both conditions);
2. task jobs: one per (condition, run) -- load the features, learn the task for ``episodes``
   episodes, log every episode, evaluate greedily, save the policy, write result.json last.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._agent import build_agent, build_world, learn_features, run_episode, seeds_for
from ._config import ResolvedExperiment, build_models, config_hash, dump_yaml, load_experiment
from ._errors import SoptaError
from ._interfaces import BuildContext, FeatureLearner, Runner
from ._registry import Registry, get_registry
from ._store import EpisodeLog, ResultsStore, finite_json, read_json, write_json
from ._version import __version__

__all__ = ["compare_cli", "plot_cli", "run_experiment", "run_experiment_cli"]


# -- jobs (module-level functions: they travel to worker processes and Ray tasks) ------------
@dataclass(frozen=True)
class FeatureJob:
    out: str
    feature_hash: str
    run: int
    seed: int
    agent: dict[str, Any]
    config_dir: str
    plugins: list[str] | None


@dataclass(frozen=True)
class TaskJob:
    out: str
    condition: str
    feature_hash: str
    run: int
    seed: int
    episodes: int
    final_window: int
    greedy: bool
    agent: dict[str, Any]
    config_dir: str
    plugins: list[str] | None


def _worker_setup(plugins: list[str] | None, agent: dict[str, Any]) -> tuple[Registry, Any]:
    registry = get_registry(plugins)
    agent_config = build_models(registry).agent.model_validate(agent)
    return registry, agent_config


def load_features(registry: Registry, agent_config: Any, path: Path) -> FeatureLearner:
    component = registry.get("feature_learner", agent_config.feature_learner.type)
    if component.spec.load is None:
        raise SoptaError(f"feature learner {component.name!r} cannot load saved features")
    features = component.spec.load(path)
    if not isinstance(features, FeatureLearner):
        raise SoptaError(f"{path}: loading did not give a FeatureLearner")
    return features


def feature_job(job: FeatureJob) -> dict[str, Any]:
    registry, agent_config = _worker_setup(job.plugins, job.agent)
    store = ResultsStore(Path(job.out))
    seeds = seeds_for(job.seed, job.run)
    start = time.perf_counter()
    features, report = learn_features(
        agent_config, registry, Path(job.config_dir), seeds["features"]
    )
    features.save(store.feature_file(job.feature_hash, job.run))
    info = {
        "run": job.run,
        "steps": report.steps,
        "restarts": report.restarts,
        "collisions": report.collisions,
        "coverage": report.coverage,
        "warnings": list(report.warnings),
        "units": features.n_units,
        "quantization_error": None,
        "wall_s": time.perf_counter() - start,
    }
    write_json(store.feature_report_file(job.feature_hash, job.run), info)
    return info


def task_job(job: TaskJob) -> dict[str, Any]:
    registry, agent_config = _worker_setup(job.plugins, job.agent)
    store = ResultsStore(Path(job.out))
    seeds = seeds_for(job.seed, job.run)
    start = time.perf_counter()
    features = load_features(registry, agent_config, store.feature_file(job.feature_hash, job.run))
    agent = build_agent(
        agent_config, registry, features, config_dir=Path(job.config_dir), seeds=seeds
    )
    run_dir = store.reset_run(job.condition, job.run)
    rng = np.random.default_rng(seeds["world"])
    returns = []
    with EpisodeLog(store.episodes_file(job.condition, job.run)) as log:
        for episode in range(job.episodes):
            record = run_episode(agent, rng, episode=episode)
            returns.append(record.ret)
            log.append(record.row())
    greedy: dict[str, Any] | None = None
    if job.greedy:
        record = run_episode(
            agent, np.random.default_rng(seeds["evaluation"]), learn=False, record=True
        )
        greedy = {
            "ret": record.ret,
            "reached_goal": record.reached_goal,
            "decisions": record.decisions,
            "steps": record.steps,
            "collisions": record.collisions,
        }
        write_json(
            run_dir / "greedy.json",
            {
                **greedy,
                "trajectory": record.trajectory,
                "option_starts": record.option_starts,
                "options": record.option_names,
            },
        )
    suffix = getattr(agent.learner, "file_suffix", ".npz")
    agent.learner.save(run_dir / f"policy{suffix}")
    window = returns[-job.final_window :]
    result = {
        "condition": job.condition,
        "run": job.run,
        "episodes": job.episodes,
        "final_return": float(np.mean(window)),
        "greedy": greedy,
        "wall_s": time.perf_counter() - start,
    }
    write_json(store.result_file(job.condition, job.run), result)
    return result


# -- the driver ----------------------------------------------------------------------------
def _feature_hash(agent: dict[str, Any]) -> str:
    return config_hash({k: agent[k] for k in ("world", "explorer", "feature_learner")})


def _plugin_versions(registry: Registry) -> dict[str, dict[str, str]]:
    return {
        name: {
            "distribution": registry.provider(name).distribution,
            "version": registry.provider(name).version,
        }
        for name in registry.plugin_names
    }


def run_experiment(
    experiment: ResolvedExperiment,
    out: Path,
    *,
    resume: bool = False,
    quiet: bool = False,
    runner: Runner | None = None,
) -> dict[str, Any]:
    """Run (or finish) the experiment into ``out`` and return the summary."""
    config = experiment.config
    registry = experiment.registry
    resolved = experiment.resolved_dict()
    # the runner does not change any result, so it is not part of the identity of the work
    identity = {k: v for k, v in resolved.items() if k != "runner"}
    meta = {
        "experiment": experiment.name,
        "sopta_version": __version__,
        "config_hash": config_hash(identity),
        "config_file": str(experiment.path) if experiment.path else None,
        "plugins": _plugin_versions(registry),
        "config": resolved,
    }
    store = ResultsStore(out)
    resuming = store.open(meta, resume=resume)
    if not resuming:
        (out / "config.yaml").write_text(dump_yaml(resolved), encoding="utf-8")
    plugins = list(config.plugins) if config.plugins is not None else None
    config_dir = str(experiment.config_dir.resolve())
    agents = {name: agent.model_dump(mode="json") for name, agent in experiment.conditions.items()}
    hashes = {name: _feature_hash(agent) for name, agent in agents.items()}

    feature_jobs: list[FeatureJob] = []
    seen: set[tuple[str, int]] = set()
    for name, agent in agents.items():
        for run in range(config.runs):
            key = (hashes[name], run)
            if key in seen or store.features_done(*key):
                seen.add(key)
                continue
            seen.add(key)
            feature_jobs.append(
                FeatureJob(str(out), hashes[name], run, config.seed, agent, config_dir, plugins)
            )
    task_jobs = [
        TaskJob(
            str(out),
            name,
            hashes[name],
            run,
            config.seed,
            config.episodes,
            config.evaluation.final_window,
            config.evaluation.greedy,
            agent,
            config_dir,
            plugins,
        )
        for name, agent in agents.items()
        for run in range(config.runs)
        if not store.run_done(name, run)
    ]
    if runner is None:
        runner = registry.build(
            "runner", config.runner, BuildContext(config_dir=experiment.config_dir)
        )
    total_runs = len(agents) * config.runs
    monitor = _Progress(store, agents, config.runs, config.episodes, enabled=not quiet)
    start = time.perf_counter()
    previous_wall = (
        read_json(out / "progress.json")["wall_s"] if (out / "progress.json").is_file() else 0.0
    )

    def checkpoint_wall() -> None:
        write_json(out / "progress.json", {"wall_s": previous_wall + time.perf_counter() - start})

    monitor.start()
    try:
        if feature_jobs:
            monitor.phase(f"learning {len(feature_jobs)} feature set(s)")
            runner.map(feature_job, feature_jobs, lambda i, r: checkpoint_wall())
        monitor.phase(
            f"{total_runs - len(task_jobs)}/{total_runs} runs already complete" if resuming else ""
        )
        runner.map(task_job, task_jobs, lambda i, r: checkpoint_wall())
    finally:
        monitor.stop()
        runner.close()
    wall = previous_wall + time.perf_counter() - start
    summary = summarize_store(
        store, experiment.name, list(agents), config.runs, config.evaluation.final_window, wall
    )
    write_json(out / "summary.json", summary)
    draw_figures(store, registry)
    return summary


def summarize_store(
    store: ResultsStore,
    name: str,
    conditions: Sequence[str],
    runs: int,
    final_window: int,
    wall_s: float,
) -> dict[str, Any]:
    from ._stats import summarize

    out: dict[str, Any] = {"experiment": name, "wall_s": wall_s, "conditions": {}}
    for condition in conditions:
        finals, reached, decisions, steps = [], [], [], []
        episodes = 0
        for run in range(runs):
            if not store.run_done(condition, run):
                raise SoptaError(f"{store.run_dir(condition, run)}: run is not complete")
            log = store.read_episodes(condition, run)
            episodes = len(log["ret"])
            finals.append(float(log["ret"][-final_window:].mean()))
            result = read_json(store.result_file(condition, run))
            greedy = result.get("greedy")
            if greedy is not None:
                reached.append(bool(greedy["reached_goal"]))
                if greedy["reached_goal"]:
                    decisions.append(greedy["decisions"])
                    steps.append(greedy["steps"])
        out["conditions"][condition] = {
            "runs": runs,
            "episodes": episodes,
            "final_return": summarize(np.array(finals)),
            "final_returns": finals,
            "greedy": {
                "reached_goal": float(np.mean(reached)) if reached else None,
                "decisions_to_goal": float(np.median(decisions)) if decisions else None,
                "steps_to_goal": float(np.median(steps)) if steps else None,
            },
        }
    return dict(finite_json(out))


# -- figures -------------------------------------------------------------------------------
def _returns_matrix(store: ResultsStore, condition: str) -> np.ndarray:
    runs = sorted(
        int(p.name.split("-")[1])
        for p in (store.root / "conditions" / condition).glob("run-*")
        if store.run_done(condition, int(p.name.split("-")[1]))
    )
    rows = [store.read_episodes(condition, run)["ret"] for run in runs]
    if not rows:
        raise SoptaError(f"{store.root}: condition {condition!r} has no complete run")
    length = min(len(r) for r in rows)
    return np.stack([r[:length] for r in rows])


def draw_figures(store: ResultsStore, registry: Registry) -> list[Path]:
    """Figures 3, 4 and 5 into DIR/figures, from the store alone; returns the files written."""
    from ._figures import plot_learning_curves, plot_prototypes

    meta = read_json(store.experiment_file)
    figures = store.root / "figures"
    figures.mkdir(exist_ok=True)
    written: list[Path] = []
    conditions = [
        c for c in meta["config"]["conditions_resolved"] if (store.root / "conditions" / c).is_dir()
    ]
    curves = {c: _returns_matrix(store, c) for c in conditions}
    path = figures / "figure4_learning_curves.png"
    plot_learning_curves(curves, path, title=f"{meta['experiment']}: return per episode")
    written.append(path)
    models = build_models(registry)
    config_dir = Path(meta["config_file"]).parent if meta.get("config_file") else Path.cwd()
    drawn_features: set[str] = set()
    for condition in conditions:
        agent_dict = meta["config"]["conditions_resolved"][condition]
        agent_config = models.agent.model_validate(agent_dict)
        world = build_world(agent_config, registry, config_dir)
        fhash = _feature_hash(agent_dict)
        if fhash not in drawn_features and store.feature_file(fhash, 0).is_file():
            drawn_features.add(fhash)
            features = load_features(registry, agent_config, store.feature_file(fhash, 0))
            suffix = (
                ""
                if len({_feature_hash(a) for a in meta["config"]["conditions_resolved"].values()})
                == 1
                else f"_{condition}"
            )
            path = figures / f"figure3_prototypes{suffix}.png"
            sensor = world.sensor
            angles = (
                sensor.angles
                if sensor.angles is not None
                else np.linspace(-np.pi / 2, np.pi / 2, features.dim)
            )
            plot_prototypes(
                features.prototypes,
                angles,
                sensor.max_value,
                path,
                title=f"{features.n_units} learned prototypes (run 0)",
            )
            written.append(path)
        greedy_file = _greedy_to_draw(store, condition)
        if greedy_file is not None:
            greedy = read_json(greedy_file)
            run_label = greedy_file.parent.name
            trajectory = np.array(greedy["trajectory"])
            markers = np.array(greedy["option_starts"])
            path = figures / f"figure5_{condition}.png"
            outcome = "reached the goal" if greedy["reached_goal"] else "did not reach the goal"
            try:
                world.render(
                    path,
                    trajectory=trajectory,
                    markers=markers,
                    title=f"{condition} ({run_label}): greedy episode, {greedy['decisions']} "
                    f"decisions, {greedy['steps']} steps, {outcome}",
                )
                written.append(path)
            except NotImplementedError:
                pass
    return written


def _greedy_to_draw(store: ResultsStore, condition: str) -> Path | None:
    """Figure 5 shows a greedy episode that reached the goal, as the paper does: among the runs
    whose greedy episode reached it, the one with the median number of decisions (the figure
    summary.json reports; lower index on ties). Run 0's episode when none did. The title
    names the run."""
    files = sorted(
        (store.root / "conditions" / condition).glob("run-*/greedy.json"),
        key=lambda p: int(p.parent.name.split("-")[1]),
    )
    reached = [(read_json(p)["decisions"], i, p) for i, p in enumerate(files)]
    reached = [item for item in reached if read_json(item[2]).get("reached_goal")]
    if reached:
        reached.sort()
        return reached[(len(reached) - 1) // 2][2]
    return files[0] if files else None


# -- progress --------------------------------------------------------------------------------
class _Progress:
    """A live display fed by the episode logs on disk (works for any runner)."""

    def __init__(
        self,
        store: ResultsStore,
        agents: dict[str, Any],
        runs: int,
        episodes: int,
        *,
        enabled: bool,
    ) -> None:
        self.store = store
        self.conditions = list(agents)
        self.runs = runs
        self.episodes = episodes
        self.enabled = enabled and sys.stderr.isatty()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._message = ""

    def phase(self, message: str) -> None:
        self._message = message

    def start(self) -> None:
        if self.enabled:
            self._thread = threading.Thread(target=self._loop, daemon=True)
            self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def _scan(self) -> tuple[int, list[tuple[str, int, int, float]]]:
        done_episodes = 0
        active = []
        for condition in self.conditions:
            for run in range(self.runs):
                if self.store.run_done(condition, run):
                    done_episodes += self.episodes
                    continue
                path = self.store.episodes_file(condition, run)
                if not path.is_file():
                    continue
                try:
                    log = self.store.read_episodes(condition, run, complete_only=False)
                except (SoptaError, ValueError, OSError):
                    continue
                n = len(log["ret"])
                done_episodes += n
                mean = float(log["ret"][-50:].mean()) if n else float("nan")
                active.append((condition, run, n, mean))
        return done_episodes, active

    def _loop(self) -> None:
        from rich.console import Group
        from rich.live import Live
        from rich.progress import (
            BarColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )
        from rich.text import Text

        total = len(self.conditions) * self.runs * self.episodes
        bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            TextColumn("{task.completed:,.0f}/{task.total:,.0f} episodes"),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
        )
        task = bar.add_task("all runs", total=total)
        with Live(
            console=None, refresh_per_second=2, transient=False, redirect_stderr=False
        ) as live:
            while not self._stop.is_set():
                done, active = self._scan()
                bar.update(task, completed=done)
                lines = [
                    Text(
                        f"  {cond:>12s} run {run:3d}: {n:4d}/{self.episodes} episodes, "
                        f"mean return (last 50) {mean:9.1f}"
                    )
                    for cond, run, n, mean in active[:8]
                ]
                header = [Text(self._message)] if self._message else []
                live.update(Group(*header, bar, *lines))
                self._stop.wait(0.5)
            done, _ = self._scan()
            bar.update(task, completed=done)
            live.update(Group(bar))


# -- CLI entry points ------------------------------------------------------------------------
def run_experiment_cli(args: argparse.Namespace) -> int:
    overrides = list(args.overrides)
    if args.runner:
        overrides.append(f"runner.type={args.runner}")
    if args.workers is not None:
        overrides.append(f"runner.workers={args.workers}")
    experiment = load_experiment(args.config, overrides)
    out = args.out or Path("runs") / experiment.name
    quiet = args.quiet or not sys.stderr.isatty()
    summary = run_experiment(experiment, out, resume=args.resume, quiet=quiet)
    print(format_summary(summary))
    print(f"results in {out} (summary.json, figures/)")
    return 0


def _num(value: float | None, spec: str = ".1f") -> str:
    return "n/a" if value is None else format(value, spec)


def format_summary(summary: dict[str, Any]) -> str:
    lines = [f"experiment {summary['experiment']}: wall time {summary['wall_s']:.1f} s"]
    for name, cond in summary["conditions"].items():
        fr = cond["final_return"]
        greedy = cond["greedy"]
        reach = greedy["reached_goal"]
        reach_text = f"{100 * reach:.0f}%" if reach is not None else "n/a"
        lo, hi = fr["ci95"]
        text = (
            f"  {name:>12s}: final return {_num(fr['mean'])} +- {_num(fr['se'])} "
            f"(95% CI {_num(lo)}..{_num(hi)}) over {cond['runs']} runs; "
            f"greedy policy reaches the goal in {reach_text} of runs"
        )
        if greedy["decisions_to_goal"] is not None:
            text += (
                f", median {greedy['decisions_to_goal']:.0f} decisions / "
                f"{greedy['steps_to_goal']:.0f} steps"
            )
        lines.append(text)
    return "\n".join(lines)


def plot_cli(target: Sequence[str], out: Path | None) -> int:
    if target[0] == "features":
        if len(target) != 2:
            raise SoptaError("usage: sopta plot features FILE [--out PNG]")
        return _plot_features(get_registry(), Path(target[1]), out)
    for item in target:
        store = ResultsStore(Path(item))
        if not store.is_experiment():
            raise SoptaError(f"{item}: not a sopta results directory (no experiment.json)")
        plugins = read_json(store.experiment_file)["config"].get("plugins")
        for path in draw_figures(store, get_registry(plugins)):
            print(path)
    return 0


def _plot_features(registry: Registry, path: Path, out: Path | None) -> int:
    from ._figures import plot_prototypes
    from ._state_io import load_state

    _, meta = load_state(path, kind="feature_learner")  # refuses foreign/corrupted files
    name = str(meta["sopta_component"])
    component = registry.get("feature_learner", name)
    if component.spec.load is None:
        raise SoptaError(f"feature learner {name!r} cannot load saved features")
    features = component.spec.load(path)
    angles = np.linspace(-np.pi / 2, np.pi / 2, features.dim)
    max_range = float(np.max(features.prototypes)) if features.n_units else 1.0
    target = out or path.with_suffix(".png")
    plot_prototypes(
        features.prototypes,
        angles,
        max_range,
        target,
        title=f"{features.n_units} prototypes ({name})",
    )
    print(target)
    return 0


def compare_cli(dirs: Sequence[Path], *, as_json: bool = False) -> int:
    import json

    from ._stats import probability_of_improvement

    rows: list[dict[str, Any]] = []
    finals: dict[str, np.ndarray] = {}
    for directory in dirs:
        summary_file = directory / "summary.json"
        if not summary_file.is_file():
            raise SoptaError(f"{directory}: no summary.json (run not finished?)")
        summary = read_json(summary_file)
        for name, cond in summary["conditions"].items():
            label = name if len(dirs) == 1 else f"{summary['experiment']}/{name}"
            finals[label] = np.array(cond["final_returns"])
            rows.append(
                {
                    "condition": label,
                    **cond["final_return"],
                    "runs": cond["runs"],
                    "greedy": cond["greedy"],
                }
            )
    pairs: list[dict[str, Any]] = []
    labels = list(finals)
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            poi = probability_of_improvement(finals[a], finals[b], reps=2000, seed=0)
            pairs.append({"a": a, "b": b, **poi})
    if as_json:
        print(json.dumps({"conditions": rows, "probability_of_improvement": pairs}, indent=2))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title="final return (mean over the last episodes of each run)")
    for column in ("condition", "runs", "mean", "se", "95% CI", "greedy reaches goal"):
        table.add_column(column)
    for row in rows:
        reach = row["greedy"]["reached_goal"]
        table.add_row(
            row["condition"],
            str(row["runs"]),
            f"{row['mean']:.1f}",
            f"{row['se']:.1f}",
            f"[{row['ci95'][0]:.1f}, {row['ci95'][1]:.1f}]",
            f"{100 * reach:.0f}%" if reach is not None else "n/a",
        )
    console = Console()
    console.print(table)
    if pairs:
        poi_table = Table(title="probability of improvement P(A > B) over runs")
        for column in ("A", "B", "P(A > B)", "95% CI"):
            poi_table.add_column(column)
        for pair in pairs:
            poi_table.add_row(
                pair["a"],
                pair["b"],
                f"{pair['p']:.3f}",
                f"[{pair['ci95'][0]:.3f}, {pair['ci95'][1]:.3f}]",
            )
        console.print(poi_table)
    return 0
