"""``sopta inspect DIR``: why runs of an experiment succeed or fail, per condition and run.

Reads only the results store: the episode logs (goal share per block of training episodes,
decisions and steps per episode), each run's causal map (self-loops, how deterministic the
options are, how far the places where a distinctive state was reached spread), its greedy
episode (where it looped) and the feature reports (quantization error, units in use).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .._analysis.diagnostics import goal_share_per_block, greedy_loop, option_statistics
from .._base.errors import SoptaError
from .._config.registry import Registry, get_registry
from .._experiment.jobs import (
    MEMORY_FILE,
    PLACES_FILE,
    load_causal_map,
    load_memory,
    load_places,
)
from .._experiment.store import ResultsStore, finite_json, read_json

__all__ = ["inspect_cli", "inspect_store"]


def inspect_store(
    store: ResultsStore, registry: Registry, *, block: int = 100, min_count: int = 5
) -> dict[str, Any]:
    """The diagnostics of every complete run of ``store``, per condition, with pooled values."""
    if block < 1:
        raise SoptaError(f"inspect: --block must be at least 1, got {block}")
    meta = store.read_experiment()
    config = meta["config"]
    out: dict[str, Any] = {"experiment": meta["experiment"], "block": block, "conditions": {}}
    for condition in config["conditions_resolved"]:
        runs, incomplete = [], []
        for run in range(int(config["runs"])):
            if store.run_done(condition, run):
                runs.append(_inspect_run(store, registry, condition, run, block, min_count))
            else:
                problem = store.run_problem(condition, run) or "not run yet"
                incomplete.append({"run": run, "problem": problem})
        out["conditions"][condition] = {
            # what the causal map's executions are: options, or one-step primitive actions
            "actions": config["conditions_resolved"][condition]["actions"]["type"],
            "runs": runs,
            "incomplete": incomplete,
            "pooled": _pool(runs),
        }
    out["features"] = _feature_reports(store)
    return dict(finite_json(out))


def _inspect_run(
    store: ResultsStore, registry: Registry, condition: str, run: int, block: int, min_count: int
) -> dict[str, Any]:
    log = store.read_episodes(condition, run)
    result = read_json(store.result_file(condition, run))
    record: dict[str, Any] = {
        "run": run,
        "feature_set": result.get("feature_set", run),
        "episodes": len(log["ret"]),
        "goal_share_per_block": goal_share_per_block(log["reached_goal"], block),
        "decisions_per_episode": float(log["decisions"].mean()) if len(log["ret"]) else None,
        "steps_per_episode": float(log["steps"].mean()) if len(log["ret"]) else None,
        "greedy": None,
        "options": None,
        # where the task job measured them (runs with high-level actions): place quality
        "place_quality": result.get("place_quality"),
        # which episode loop ran it (results written before the compiled path have none)
        "episode_path": result.get("episode_path"),
    }
    greedy = store.read_greedy(condition, run)
    if greedy is not None:
        loop = None
        if not greedy.get("reached_goal") and greedy.get("winners") is not None:
            found = greedy_loop(greedy["winners"], greedy["options"], greedy["option_starts"])
            loop = found.as_dict() if found is not None else None
        record["greedy"] = {
            "reached_goal": bool(greedy["reached_goal"]),
            "decisions": int(greedy["decisions"]),
            "steps": int(greedy["steps"]),
            "ret": float(greedy["ret"]),
            "loop": loop,
        }
    record["places"] = _saved_places(store, registry, condition, run)
    map_file = store.run_dir(condition, run) / "causal_map.npz"
    if map_file.is_file():
        causal_map = load_causal_map(registry, map_file)
        stats = option_statistics(causal_map, min_count=min_count)
        record["options"] = {
            "executions": stats.executions,
            "self_loop_share": stats.self_loop_share,
            "top_outcome_share": stats.top_outcome_share,
            "position_std_median": stats.position_std_median,
            "heading_std_median_deg": _degrees(stats.heading_std_median),
            "states": stats.states,
            "pairs": stats.pairs,
        }
    return record


def _saved_places(
    store: ResultsStore, registry: Registry, condition: str, run: int
) -> dict[str, Any] | None:
    """The run's saved place model (``places.npz``) and arrival memory (``memory.npz``),
    loaded: which model, how many places it can name, how many arrivals the robot recorded
    (None: neither was saved)."""
    run_dir = store.run_dir(condition, run)
    places_file, memory_file = run_dir / PLACES_FILE, run_dir / MEMORY_FILE
    if not places_file.is_file() and not memory_file.is_file():
        return None
    saved: dict[str, Any] = {"model": None, "n_places": None, "arrivals": None}
    if places_file.is_file():
        agent = store.read_experiment()["config"]["conditions_resolved"][condition]
        name = (agent.get("places") or {}).get("type")
        if name is None:
            raise SoptaError(f"{places_file}: condition {condition!r} names no place model")
        model = load_places(registry, name, places_file)
        saved.update(model=name, n_places=int(model.n_places))
    if memory_file.is_file():
        memory = load_memory(memory_file)
        _, _, end, _, _ = memory.table()
        saved.update(
            arrivals=memory.arrivals,
            arrivals_at_goal=int((end == memory.goal_node).sum()),
            states_reached=len(np.unique(end[end < memory.goal_node])),
        )
    return saved


def _degrees(radians: float | None) -> float | None:
    return None if radians is None else float(np.degrees(radians))


def _mean(values: list[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return float(np.mean(present)) if present else None


def _median(values: list[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return float(np.median(present)) if present else None


def _pool(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Means over runs (medians for the spreads), and what the greedy episodes did."""
    greedy = [r["greedy"] for r in runs if r["greedy"] is not None]
    options = [r["options"] for r in runs if r["options"] is not None]
    places = [r["place_quality"] for r in runs if r.get("place_quality")]
    blocks = [r["goal_share_per_block"] for r in runs if r["goal_share_per_block"]]
    width = min((len(b) for b in blocks), default=0)
    loops = [g["loop"] for g in greedy if g["loop"] is not None]
    return {
        "runs": len(runs),
        "goal_share_per_block": [float(np.mean([b[i] for b in blocks])) for i in range(width)],
        "runs_that_never_reach_the_goal": sum(1 for b in blocks if max(b) == 0.0),
        "decisions_per_episode": _mean([r["decisions_per_episode"] for r in runs]),
        "steps_per_episode": _mean([r["steps_per_episode"] for r in runs]),
        "greedy_reached_goal": sum(1 for g in greedy if g["reached_goal"]),
        "greedy_episodes": len(greedy),
        "greedy_loops": {
            "self_loops": sum(1 for loop in loops if loop["period"] == 1),
            "longer_cycles": sum(1 for loop in loops if loop["period"] > 1),
        },
        "self_loop_share": _mean([o["self_loop_share"] for o in options]),
        "top_outcome_share": _mean([o["top_outcome_share"] for o in options]),
        "position_std_median": _median([o["position_std_median"] for o in options]),
        "heading_std_median_deg": _median([o["heading_std_median_deg"] for o in options]),
        "view_loglik": _median([q.get("view_loglik") for q in places]),
        "view_loglik_winner": _median([q.get("view_loglik_winner") for q in places]),
        "episode_paths": _paths(runs),
    }


def _paths(runs: list[dict[str, Any]]) -> dict[str, int]:
    """How many runs each episode loop ran, by ``path`` (and why not compiled)."""
    counts: dict[str, int] = {}
    for run in runs:
        path = run.get("episode_path")
        key = "not recorded" if path is None else path["path"]
        if path is not None and path.get("reason"):
            key += f" ({path['reason']})"
        counts[key] = counts.get(key, 0) + 1
    return counts


def _feature_reports(store: ResultsStore) -> list[dict[str, Any]]:
    reports = []
    base = store.root / "features"
    for path in sorted(base.glob("*/set-*.json")) if base.is_dir() else []:
        report = read_json(path)
        reports.append(
            {
                "features": path.parent.name,
                "feature_set": report.get("feature_set"),
                "units": report.get("units"),
                "coverage": report.get("coverage"),
                "quantization_error": report.get("quantization_error"),
                "units_used": report.get("units_used"),
            }
        )
    return reports


# -- the command -----------------------------------------------------------------------------
def inspect_cli(directory: Path, *, as_json: bool = False, block: int = 100) -> int:
    store = ResultsStore(directory)
    plugins = store.read_experiment()["config"].get("plugins")
    report = inspect_store(store, get_registry(plugins), block=block)
    if as_json:
        print(json.dumps(report, indent=2))
        return 0
    print(format_inspection(report))
    return 0


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.0f}%"


def _num(value: float | None, spec: str = ".1f") -> str:
    return "n/a" if value is None else format(value, spec)


def format_inspection(report: dict[str, Any]) -> str:
    lines = [
        f"experiment {report['experiment']} (goal share per block of {report['block']} "
        "training episodes)"
    ]
    for name, condition in report["conditions"].items():
        pooled = condition["pooled"]
        lines.append(f"\n{name}:")
        lines.append(
            f"  goal share per block: {' '.join(_pct(v) for v in pooled['goal_share_per_block'])}"
            f"; runs that never reach the goal: {pooled['runs_that_never_reach_the_goal']}"
            f" of {pooled['runs']}"
        )
        lines.append(
            f"  per episode: {_num(pooled['decisions_per_episode'])} decisions, "
            f"{_num(pooled['steps_per_episode'], '.0f')} primitive steps"
        )
        paths = ", ".join(f"{key}: {n}" for key, n in pooled["episode_paths"].items())
        lines.append(f"  episode loop (runs): {paths or 'n/a'}")
        loops = pooled["greedy_loops"]
        lines.append(
            f"  greedy episodes reaching the goal: {pooled['greedy_reached_goal']} of "
            f"{pooled['greedy_episodes']}; failed ones ending in a self-loop: "
            f"{loops['self_loops']}, in a longer cycle: {loops['longer_cycles']}"
        )
        # under primitive actions each execution is one step, which mostly leaves the winner
        # where it was: the share means something else than an option's self-loop
        executed = (
            "options"
            if condition.get("actions", "options") == "options"
            else "primitive actions (one step each)"
        )
        lines.append(
            f"  {executed}: self-loops {_pct(pooled['self_loop_share'])} of executions, most "
            f"frequent outcome {_pct(pooled['top_outcome_share'])}; where a state is reached: "
            f"median spread {_num(pooled['position_std_median'], '.2f')} m, "
            f"{_num(pooled['heading_std_median_deg'], '.0f')} deg"
        )
        if pooled["view_loglik"] is not None:
            lines.append(
                f"  held-out log-likelihood of the next view per execution: "
                f"{_num(pooled['view_loglik'], '.3f')} (first-order winner counts: "
                f"{_num(pooled['view_loglik_winner'], '.3f')})"
            )
        saved = [r["places"] for r in condition["runs"] if r.get("places")]
        models = sorted({str(p["model"]) for p in saved if p["model"] is not None})
        if models:
            sizes = sorted({int(p["n_places"]) for p in saved if p["n_places"] is not None})
            lines.append(
                f"  saved place model: {', '.join(models)} in {len(saved)} runs, "
                f"{'/'.join(str(n) for n in sizes)} places"
            )
        lines.append(
            "  run  set  goal share per block        greedy                        self-loops  top "
            "outcome  spread"
        )
        for run in condition["runs"]:
            greedy = run["greedy"]
            if greedy is None:
                greedy_text = "n/a"
            elif greedy["reached_goal"]:
                greedy_text = f"goal, {greedy['decisions']} decisions"
            elif greedy["loop"] is not None:
                loop = greedy["loop"]
                greedy_text = f"loop of {loop['period']} from decision {loop['start']}"
            else:
                greedy_text = "no goal"
            options = run["options"] or {}
            blocks = " ".join(_pct(v) for v in run["goal_share_per_block"])
            lines.append(
                f"  {run['run']:3d}  {run['feature_set']:3d}  {blocks:26s}  {greedy_text:28s}  "
                f"{_pct(options.get('self_loop_share')):>10s}  "
                f"{_pct(options.get('top_outcome_share')):>11s}  "
                f"{_num(options.get('position_std_median'), '.2f')} m"
            )
        for missing in condition.get("incomplete", []):
            lines.append(f"  {missing['run']:3d}  not included: {missing['problem']}")
    features = report["features"]
    if features:
        qe = _mean([f["quantization_error"] for f in features])
        used = _mean([f["units_used"] for f in features])
        coverage = _mean([f["coverage"] for f in features])
        lines.append(
            f"\nfeatures: {len(features)} set(s); mean quantization error {_num(qe, '.3f')}, "
            f"units in use {_pct(used)}, exploration coverage {_pct(coverage)}"
        )
    return "\n".join(lines)
