"""``sopta map DIR``: the causal map of a run, its size and its picture.

Prints, per condition with high-level actions (or the one named), the size of the run's causal
map -- the distinctive states it knows, its distinct transitions (state, option) -> next state,
the executions behind them, and the share of its (state, option) pairs that are deterministic
(every execution of the pair, tried at least twice, ended in the same next state) -- and writes
its picture: the option graph with the run's greedy route.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .._analysis.diagnostics import option_statistics
from .._analysis.option_graph import plot_option_graph
from .._base.errors import SoptaError
from .._config.models import build_models
from .._config.registry import Registry, get_registry
from .._experiment.assembly import build_world
from .._experiment.jobs import load_causal_map
from .._experiment.recorded import recorded_experiment
from .._experiment.store import ResultsStore, finite_json
from .._runtime.causal_map import CausalMap
from .._runtime.options import option_names
from .writing import writing_into

__all__ = ["map_cli", "map_size"]


def map_size(causal_map: CausalMap, *, min_tries: int = 2) -> dict[str, Any]:
    """States, distinct transitions, executions, and how deterministic the map is."""
    stats = option_statistics(causal_map, min_count=1)
    states = {p["state"] for p in stats.pairs} | {s["state"] for s in stats.states}
    tried = [p for p in stats.pairs if p["executions"] >= min_tries]
    return {
        "states": len(states),
        "transitions": stats.transitions,
        "executions": stats.executions,
        "pairs_tried": len(tried),
        "deterministic_share": sum(p["top_share"] == 1.0 for p in tried) / len(tried)
        if tried
        else None,
        "top_outcome_share": stats.top_outcome_share,
        "min_tries": min_tries,
    }


def conditions_with_options(
    resolved: dict[str, Any], condition: str | None, root: Path
) -> list[str]:
    """The named condition, or every condition with high-level actions."""
    if condition is not None:
        if condition not in resolved:
            raise SoptaError(f"{root}: no condition {condition!r}; it has {', '.join(resolved)}")
        return [condition]
    chosen = [n for n, a in resolved.items() if a["actions"]["type"] != "primitive"]
    if not chosen:
        raise SoptaError(f"{root}: no condition with high-level actions (name one)")
    return chosen


def map_cli(
    directory: Path,
    *,
    run: int = 0,
    condition: str | None = None,
    out: Path | None = None,
    as_json: bool = False,
) -> int:
    store = ResultsStore(directory)
    meta, config_dir = recorded_experiment(store, "sopta map")
    registry = get_registry(meta["config"].get("plugins"))
    resolved = meta["config"]["conditions_resolved"]
    chosen = conditions_with_options(resolved, condition, directory)
    report: dict[str, Any] = {"experiment": meta["experiment"], "run": run, "conditions": {}}
    runs = int(meta["config"]["runs"])
    if not 0 <= run < runs:
        raise SoptaError(
            f"--run {run}: {directory} has {runs} run(s), numbered 0..{runs - 1}"
            if runs
            else f"--run {run}: {directory} has no runs"
        )
    pictures = out if out is not None and len(chosen) == 1 else None
    with writing_into(store, pictures):
        _map_conditions(store, registry, resolved, chosen, run, pictures, config_dir, report)
    if not report["conditions"]:
        raise SoptaError(f"{directory}: no condition with high-level actions (name one)")
    if as_json:
        print(json.dumps(finite_json(report), indent=2))
        return 0
    for name, entry in report["conditions"].items():
        share = entry["deterministic_share"]
        share_text = "n/a" if share is None else f"{100 * share:.0f}%"
        print(
            f"{name} (run {run}): {entry['states']} states, {entry['transitions']} transitions "
            f"from {entry['executions']} executions; {share_text} of the {entry['pairs_tried']} "
            f"(state, option) pairs tried at least {entry['min_tries']} times are deterministic"
        )
        if entry["picture"]:
            print(f"  picture: {entry['picture']}")
    return 0


def _map_conditions(
    store: ResultsStore,
    registry: Registry,
    resolved: dict[str, Any],
    chosen: list[str],
    run: int,
    out: Path | None,
    config_dir: Path,
    report: dict[str, Any],
) -> None:
    """Size and picture of run ``run``'s map for each condition in ``chosen``, into report."""
    models = build_models(registry)
    for name in chosen:
        agent = resolved[name]
        map_file = store.run_dir(name, run) / "causal_map.npz"
        if not store.run_done(name, run) or not map_file.is_file():
            problem = store.run_problem(name, run) or "it saved no causal map"
            raise SoptaError(f"{store.run_dir(name, run)}: no causal map to show ({problem})")
        causal_map = load_causal_map(registry, map_file)
        size = map_size(causal_map)
        world = build_world(models.agent.model_validate(agent), registry, config_dir)
        laws = [law["type"] for law in agent["actions"].get("laws", [])]
        names = option_names(world.action_names, laws) if laws else list(world.action_names)
        greedy = store.read_greedy(name, run)
        route = greedy.get("winners") if greedy is not None else None
        target = (
            out if out is not None else store.root / "figures" / f"causal_map_{name}_run-{run}.png"
        )
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            plot_option_graph(
                world,
                causal_map,
                names,
                target,
                title=f"{name} (run {run}): causal map of {size['executions']} executions, "
                f"{size['states']} states; greedy route in gold",
                route=route,
            )
            picture: str | None = str(target)
        except NotImplementedError:
            picture = None
        report["conditions"][name] = {**size, "picture": picture}
