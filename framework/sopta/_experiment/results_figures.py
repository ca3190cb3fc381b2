"""The figures of a results directory (Figures 3, 4 and 5), drawn from the store alone."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .._base.errors import SoptaError
from .._config.models import build_models
from .._config.registry import Registry
from .._runtime.interfaces import World
from .assembly import build_world
from .jobs import feature_hash, load_features
from .recorded import recorded_experiment
from .store import ResultsStore

__all__ = ["draw_figures"]


def _verified_runs(store: ResultsStore, condition: str, runs: int) -> list[int]:
    """The runs of a condition that verify, among those the experiment has: a copied
    ``run-1-backup`` (or any other directory) is no run of it."""
    return [run for run in range(runs) if store.run_done(condition, run)]


def _returns_matrix(store: ResultsStore, condition: str, n_runs: int) -> np.ndarray:
    runs = _verified_runs(store, condition, n_runs)
    rows = [store.read_episodes(condition, run)["ret"] for run in runs]
    if not rows:
        raise SoptaError(f"{store.root}: condition {condition!r} has no complete run")
    length = min(len(r) for r in rows)
    return np.stack([r[:length] for r in rows])


def draw_figures(store: ResultsStore, registry: Registry, out: Path | None = None) -> list[Path]:
    """Figures 3, 4 and 5 and the option graph into ``out`` (default DIR/figures), from the
    store alone; returns the files written."""
    from .._analysis.figures import plot_learning_curves, plot_prototypes

    meta, config_dir = recorded_experiment(store, "sopta plot")
    n_runs = int(meta["config"]["runs"])
    figures = Path(out) if out is not None else store.root / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    conditions = [
        c for c in meta["config"]["conditions_resolved"] if (store.root / "conditions" / c).is_dir()
    ]
    curves = {c: _returns_matrix(store, c, n_runs) for c in conditions}
    path = figures / "figure4_learning_curves.png"
    plot_learning_curves(curves, path, title=f"{meta['experiment']}: return per episode")
    written.append(path)
    models = build_models(registry)
    drawn_features: set[str] = set()
    worlds: dict[str, World] = {}  # conditions that share their world draw it built once
    for condition in conditions:
        agent_dict = meta["config"]["conditions_resolved"][condition]
        agent_config = models.agent.model_validate(agent_dict)
        world_key = json.dumps(agent_dict["world"], sort_keys=True)
        if world_key not in worlds:
            worlds[world_key] = build_world(agent_config, registry, config_dir)
        world = worlds[world_key]
        fhash = feature_hash(agent_dict)
        if fhash not in drawn_features and store.features_done(fhash, 0):
            drawn_features.add(fhash)
            features = load_features(registry, agent_config, store.feature_file(fhash, 0))
            suffix = (
                ""
                if len({feature_hash(a) for a in meta["config"]["conditions_resolved"].values()})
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
        greedy_file = _greedy_to_draw(store, condition, n_runs)
        if greedy_file is not None:
            greedy = _greedy_of(store, greedy_file)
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
            graph = _draw_option_graph(
                store, registry, world, condition, agent_dict, greedy_file, figures
            )
            if graph is not None:
                written.append(graph)
    return written


def _draw_option_graph(
    store: ResultsStore,
    registry: Registry,
    world: World,
    condition: str,
    agent_dict: dict[str, Any],
    greedy_file: Path,
    figures: Path,
) -> Path | None:
    """The option graph of the run Figure 5 shows, its greedy route highlighted (conditions
    with high-level actions whose run saved a causal map)."""
    from .._analysis.option_graph import plot_option_graph
    from .jobs import load_causal_map

    map_file = greedy_file.parent / "causal_map.npz"
    if agent_dict["actions"]["type"] == "primitive" or not map_file.is_file():
        return None
    greedy = _greedy_of(store, greedy_file)
    causal_map = load_causal_map(registry, map_file)
    option_names = _option_names(registry, world, agent_dict)
    path = figures / f"option_graph_{condition}.png"
    try:
        plot_option_graph(
            world,
            causal_map,
            option_names,
            path,
            title=f"{condition} ({greedy_file.parent.name}): option graph of "
            f"{causal_map.executions} executions while learning; greedy route in gold",
            route=greedy.get("winners"),
        )
    except NotImplementedError:
        return None
    return path


def _option_names(registry: Registry, world: World, agent_dict: dict[str, Any]) -> list[str]:
    """The options' names in index order (the core's names: tf-<action>-then-...)."""
    from .._runtime.options import option_names
    from .assembly import law_short_names

    laws = [law["type"] for law in agent_dict["actions"].get("laws", [])]
    if not laws:
        return list(world.action_names)
    return option_names(world.action_names, laws, law_short_names(registry, laws))


def _greedy_of(store: ResultsStore, greedy_file: Path) -> dict[str, Any]:
    run_dir = greedy_file.parent
    greedy = store.read_greedy(run_dir.parent.name, int(run_dir.name.split("-")[1]))
    assert greedy is not None  # only verified runs with a greedy.json get here
    return greedy


def _greedy_to_draw(store: ResultsStore, condition: str, n_runs: int) -> Path | None:
    """Figure 5 shows a greedy episode that reached the goal, as the paper does: among the runs
    whose greedy episode reached it, the one with the median number of decisions (the figure
    summary.json reports; lower index on ties). Run 0's episode when none did. The title
    names the run."""
    greedy = {
        run: store.read_greedy(condition, run) for run in _verified_runs(store, condition, n_runs)
    }
    files = [store.run_dir(condition, run) / "greedy.json" for run, g in greedy.items() if g]
    reached = [
        (g["decisions"], run, store.run_dir(condition, run) / "greedy.json")
        for run, g in greedy.items()
        if g is not None and g["reached_goal"]
    ]
    if reached:
        reached.sort()
        return reached[(len(reached) - 1) // 2][2]
    return files[0] if files else None
