"""``sopta plan DIR --goal X,Y``: reach a new goal by planning on each run's causal map.

For every complete run of every condition with high-level actions (or the one named): the
robot starts at the world's start pose, in the run's world with its goal moved to (X, Y)
(``World.move_goal``; the radius is the world's, ``World.goal_region``), and acts by
:class:`CausalMapPlanner` on the run's causal map, with the run's features and options and no
new learning. Per run: reached_goal, decisions, steps; pooled:
the share of runs that reached it, and the median decisions and steps of those that did.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .._analysis.planning import CausalMapPlanner
from .._base.errors import SoptaError
from .._config.models import build_models
from .._config.registry import Registry, get_registry
from .._experiment.assembly import build_options, build_world, seeds_for
from .._experiment.jobs import feature_hash, load_causal_map, load_features, load_fitted_laws
from .._experiment.recorded import recorded_experiment
from .._experiment.store import ResultsStore, finite_json
from .._runtime.interfaces import World
from .._runtime.options import OptionContext, RepeatLimit, SelfLoopBlocker
from .map import conditions_with_options

__all__ = ["plan_cli", "plan_run", "plan_store"]

#: how often one option may be chosen from one state while acting on a plan (ends cycles that
#: a memoryless plan would repeat for ever in a deterministic world)
PLAN_MAX_REPEATS = 3


def plan_run(
    store: ResultsStore,
    registry: Registry,
    condition: str,
    run: int,
    goal: tuple[float, float],
    *,
    config_dir: Path,
    seed: int,
) -> dict[str, Any]:
    """One planned episode of run ``run`` of ``condition`` to ``goal``."""
    meta = store.read_experiment()
    agent = dict(meta["config"]["conditions_resolved"][condition])
    agent_config: Any = build_models(registry).agent.model_validate(agent)
    result = store.read_result(condition, run)
    feature_set = int(result.get("feature_set", run))
    fhash = feature_hash(meta["config"]["conditions_resolved"][condition])
    problem = store.features_problem(fhash, feature_set)
    if problem is not None or not store.features_done(fhash, feature_set):
        raise SoptaError(
            f"{store.root / 'features' / fhash}: feature set {feature_set} of run {run} of "
            f"{condition!r} does not verify ({problem or 'missing'}); sopta run --resume "
            "redoes it"
        )
    features = load_features(registry, agent_config, store.feature_file(fhash, feature_set))
    if getattr(agent_config, "places", None) is not None:
        raise SoptaError(
            f"plan: condition {condition!r} learned over places (agent.places), and planning "
            "on a map of places is not supported yet: its states are not the winners"
        )
    causal_map = load_causal_map(registry, store.run_dir(condition, run) / "causal_map.npz")
    seeds = seeds_for(seed, run)
    world = build_world(agent_config, registry, config_dir, seeds["world"])
    centre, radius = _moved_goal(world, agent_config.world.type, goal)
    options = build_options(agent_config, registry, world, config_dir)
    load_fitted_laws(store, agent, fhash, feature_set, options, condition)
    planner = CausalMapPlanner(causal_map, centre, radius)
    rules = (
        SelfLoopBlocker(len(options)),
        RepeatLimit(causal_map.n_states, len(options), PLAN_MAX_REPEATS),
    )
    observation = world.reset(np.random.default_rng(seeds["evaluation"]))
    ctx = OptionContext(world, features, 1.0, observation)
    start = ctx.winner
    decisions = 0
    stuck = False
    while not ctx.done:
        offered = _offered(rules, ctx.winner)
        option = planner.choose(ctx.winner, offered)
        if option < 0:
            stuck = True  # the map knows no option from here
            break
        ctx.begin_option()
        options[option].execute(ctx)
        decisions += 1
        for rule in rules:
            rule.update(ctx.start_winner, option, ctx.winner)
    return {
        "run": run,
        "reached_goal": bool(ctx.terminated),
        "decisions": decisions,
        "steps": ctx.episode_steps,
        "stuck": stuck,
        "destinations": list(planner.plan.destinations),
        "destinations_are": _destinations_are(
            causal_map, planner.plan.destinations, centre, radius
        ),
        # what the plan expected from the start state: None unless the plan converged and
        # reaches the goal from there with probability 1 (the map may know no way, or a way
        # with a risk of a dead end, whose cost is a penalty and not a number of steps)
        "expected_steps": _finite(float(planner.plan.cost[start]))
        if planner.plan.converged
        else None,
        "plan_converged": planner.plan.converged,
        "reach_probability": float(planner.plan.reach[start]),
    }


def _moved_goal(
    world: World, world_type: str, goal: tuple[float, float]
) -> tuple[np.ndarray, float]:
    """Move the world's goal through the World interface; return the region it now has."""
    where = f"sopta plan --goal: world {world_type!r}"
    try:
        world.move_goal(np.array(goal, dtype=np.float64))
    except SoptaError as exc:
        raise SoptaError(f"{where}: {exc}") from None
    region = world.goal_region()
    if region is None:
        raise SoptaError(
            f"{where} moved its goal but gives no goal_region(), so the planner cannot find "
            "the states nearest it"
        )
    centre, radius = region
    return np.asarray(centre, dtype=np.float64), float(radius)


def _destinations_are(
    causal_map: Any, destinations: tuple[int, ...], centre: np.ndarray, radius: float
) -> str:
    """What the plan's destinations are: the states whose mean position is at the goal, the
    state nearest it (no state and no recorded path reaches it), or none (no state is at the
    goal, but recorded paths pass it: those transitions end the plan there)."""
    if not destinations:
        return "none: recorded paths pass the goal"
    for state in destinations:
        poses = causal_map.state_poses(state)
        if poses is not None and np.hypot(*(poses.mean_position - centre)) <= radius:
            return "at the goal"
    return "the nearest state"


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _offered(rules: tuple[Any, ...], state: int) -> np.ndarray | None:
    mask = None
    for rule in rules:
        offered = rule.available(state)
        if offered is not None:
            mask = offered if mask is None else mask & offered
    return None if mask is None or not mask.any() else mask


def plan_store(
    store: ResultsStore,
    goal: tuple[float, float],
    *,
    condition: str | None = None,
    registry: Registry | None = None,
) -> dict[str, Any]:
    meta, config_dir = recorded_experiment(store, "sopta plan")
    registry = registry or get_registry(meta["config"].get("plugins"))
    resolved = meta["config"]["conditions_resolved"]
    chosen = conditions_with_options(resolved, condition, store.root)
    report: dict[str, Any] = {
        "experiment": meta["experiment"],
        "goal": [float(goal[0]), float(goal[1])],
        "conditions": {},
    }
    for name in chosen:
        runs = [
            plan_run(
                store,
                registry,
                name,
                run,
                goal,
                config_dir=config_dir,
                seed=int(meta["config"]["seed"]),
            )
            for run in range(int(meta["config"]["runs"]))
            if store.run_done(name, run) and (store.run_dir(name, run) / "causal_map.npz").is_file()
        ]
        if not runs:
            raise SoptaError(f"{store.root}: condition {name!r} has no complete run with a map")
        reached = [r for r in runs if r["reached_goal"]]
        report["conditions"][name] = {
            "runs": runs,
            "pooled": {
                "runs": len(runs),
                "reached_goal": len(reached) / len(runs),
                "decisions": float(np.median([r["decisions"] for r in reached]))
                if reached
                else None,
                "steps": float(np.median([r["steps"] for r in reached])) if reached else None,
            },
        }
    return dict(finite_json(report))


def plan_cli(
    directory: Path, goal: str, *, condition: str | None = None, as_json: bool = False
) -> int:
    try:
        x_text, y_text = goal.split(",")
        target = (float(x_text), float(y_text))
    except ValueError:
        raise SoptaError(f"--goal {goal!r}: expected X,Y in metres, e.g. --goal 9.5,5") from None
    if not all(np.isfinite(target)):
        raise SoptaError(f"--goal {goal!r}: coordinates must be finite numbers")
    report = plan_store(ResultsStore(directory), target, condition=condition)
    if as_json:
        print(json.dumps(report, indent=2))
        return 0
    for name, entry in report["conditions"].items():
        pooled = entry["pooled"]
        text = (
            f"{name}: planning to ({target[0]:g}, {target[1]:g}) reached the goal in "
            f"{sum(r['reached_goal'] for r in entry['runs'])} of {pooled['runs']} runs"
        )
        if pooled["decisions"] is not None:
            text += f", median {pooled['decisions']:.0f} decisions / {pooled['steps']:.0f} steps"
        print(text)
        for run in entry["runs"]:
            outcome = "goal" if run["reached_goal"] else ("stuck" if run["stuck"] else "no goal")
            print(
                f"  run {run['run']:3d}: {outcome}, {run['decisions']} decisions, "
                f"{run['steps']} steps"
            )
    return 0
