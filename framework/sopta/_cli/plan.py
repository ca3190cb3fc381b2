"""``sopta plan DIR``: reach a new goal by planning on each run's causal map, no learning.

For every complete run of every condition with high-level actions (or the one named), in the
run's world with its goal moved (``World.move_goal``; the radius is the world's,
``World.goal_region``), with the run's features, options, initiation rules and saved place
model, from the world's start pose. How the robot is told the goal:

- ``--goal-scan X,Y[,DEG]``: the world observes once at the goal pose (four headings 90
  degrees apart when no heading is given) to make the goal image; the destination is the node
  whose recorded views match it best, and the last metres home on the scan;
- ``--goal-odometry X,Y``: a position in the robot's odometry frame (the start pose is (0, 0)
  heading along x); the world converts it into its map through the start pose to judge
  arrival;
- ``--goal X,Y --goal-by pose``: a diagnostic; destinations by the mean simulator pose of each
  state (a privilege), acted on by the exact expected-cost planner as before.

The robot-known goals act by :class:`ReliableEdgePlanner` (plan over reliable edges, replan on
a failed prediction, learn edge success when tried). Per run: reached_goal, decisions, steps,
the plan's expected steps and its prediction failures; pooled: the share of runs that reached
the goal, the median decisions and steps of those that did.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._analysis.goals import odometry_goal, scan_goal
from .._analysis.navigation import (
    OdometryNodes,
    ReliableEdgePlanner,
    StateNodes,
    edge_table,
    navigate,
)
from .._analysis.planning import CausalMapPlanner
from .._base.errors import SoptaError
from .._config.models import build_models
from .._config.registry import Registry, get_registry
from .._experiment.assembly import Assembler, seeds_for
from .._experiment.jobs import (
    MEMORY_FILE,
    PLACES_FILE,
    feature_hash,
    load_causal_map,
    load_features,
    load_fitted_laws,
    load_memory,
    load_places,
)
from .._experiment.recorded import recorded_experiment
from .._experiment.store import ResultsStore, finite_json
from .._runtime.agent import Agent
from .._runtime.interfaces import World
from .._runtime.options import OptionContext
from .map import conditions_with_options

__all__ = ["GoalRequest", "plan_cli", "plan_run", "plan_store"]

#: the headings of a goal panorama (the laser sees 180 degrees: four scans see all round)
PANORAMA_DEG = (0.0, 90.0, 180.0, 270.0)


@dataclass(frozen=True)
class GoalRequest:
    """How the goal is given: ``kind`` ``"scan"``, ``"odometry"`` or ``"pose"`` (diagnostic);
    ``point`` (x, y): in the map's frame for scan and pose, in the odometry frame for
    odometry; ``heading_deg``: the goal scan's heading (None: a panorama)."""

    kind: str
    point: tuple[float, float]
    heading_deg: float | None = None

    @property
    def label(self) -> str:
        x, y = self.point
        if self.kind == "odometry":
            return f"odometry ({x:g}, {y:g})"
        if self.kind == "scan":
            at = "" if self.heading_deg is None else f" heading {self.heading_deg:g} deg"
            return f"a scan at ({x:g}, {y:g}){at}"
        return f"({x:g}, {y:g}) by the simulator's pose (diagnostic)"


@dataclass(frozen=True)
class PlannerSettings:
    """The reliable-edge planner's parameters (:class:`ReliableEdgePlanner`)."""

    threshold: float = 0.7
    min_tries: int = 2
    prior_weight: float = 4.0
    #: nodes: the learner's states (None), or states split by odometry cells of this size (m)
    odometry_cell: float | None = 1.0


def _agent_for_run(
    store: ResultsStore, registry: Registry, condition: str, run: int, config_dir: Path, seed: int
) -> tuple[Agent, Any, dict[str, int]]:
    """The run's agent as it ended training: its features, fitted laws, saved place model and
    initiation rules (a fresh learner, which planning does not use)."""
    meta = store.read_experiment()
    agent = dict(meta["config"]["conditions_resolved"][condition])
    agent_config: Any = build_models(registry).agent.model_validate(agent)
    result = store.read_result(condition, run)
    feature_set = int(result.get("feature_set", run))
    fhash = feature_hash(agent)
    problem = store.features_problem(fhash, feature_set)
    if problem is not None or not store.features_done(fhash, feature_set):
        raise SoptaError(
            f"{store.root / 'features' / fhash}: feature set {feature_set} of run {run} of "
            f"{condition!r} does not verify ({problem or 'missing'}); sopta run --resume "
            "redoes it"
        )
    features = load_features(registry, agent_config, store.feature_file(fhash, feature_set))
    seeds = seeds_for(seed, run)
    built = Assembler(agent_config, registry, config_dir).agent(features, seeds)
    load_fitted_laws(store, agent, fhash, feature_set, built.options, condition)
    if built.places is not None:
        path = store.run_dir(condition, run) / PLACES_FILE
        if not path.is_file():
            raise SoptaError(
                f"{path}: condition {condition!r} learned over places (agent.places), but the "
                "run saved no place model (its plugin cannot save, or the run was written by "
                "an older sopta), so its map's places cannot be recognised again"
            )
        built.places = load_places(registry, agent_config.places.type, path)
    return built, agent_config, seeds


def _moved_goal(world: World, world_type: str, goal: tuple[float, float], flag: str) -> float:
    """Move the world's goal through the World interface; return its radius."""
    where = f"sopta plan {flag}: world {world_type!r}"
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
    return float(region[1])


def _flag(request: GoalRequest) -> str:
    return {"scan": "--goal-scan", "odometry": "--goal-odometry", "pose": "--goal"}[request.kind]


def plan_run(
    store: ResultsStore,
    registry: Registry,
    condition: str,
    run: int,
    request: GoalRequest,
    *,
    config_dir: Path,
    seed: int,
    settings: PlannerSettings = PlannerSettings(),
) -> dict[str, Any]:
    """One planned episode of run ``run`` of ``condition`` to the goal ``request`` names."""
    agent, agent_config, seeds = _agent_for_run(store, registry, condition, run, config_dir, seed)
    world = agent.world
    run_dir = store.run_dir(condition, run)
    causal_map = load_causal_map(registry, run_dir / "causal_map.npz")
    flag = _flag(request)
    rng = np.random.default_rng(seeds["evaluation"])
    if request.kind == "pose":
        radius = _moved_goal(world, agent_config.world.type, request.point, flag)
        return _plan_by_pose(agent, causal_map, request, radius, rng, run)
    memory_path = run_dir / MEMORY_FILE
    if not memory_path.is_file():
        raise SoptaError(
            f"{memory_path}: run {run} of {condition!r} recorded no arrival memory (written by "
            "an older sopta): a goal the robot knows needs its recorded views and odometry; "
            "rerun the experiment, or use --goal X,Y --goal-by pose (a diagnostic)"
        )
    memory = load_memory(memory_path)
    if memory.n_states != causal_map.n_states:
        raise SoptaError(
            f"{memory_path}: {memory.n_states} states, but the causal map has {causal_map.n_states}"
        )
    nodes = (
        StateNodes(memory)
        if settings.odometry_cell is None
        else OdometryNodes(memory, settings.odometry_cell)
    )
    if request.kind == "scan":
        radius = _moved_goal(world, agent_config.world.type, request.point, flag)
        goal = scan_goal(memory, nodes, _goal_scans(world, request, flag))
    else:
        # the robot's odometry frame is the start pose's; the world, not the robot, puts the
        # goal into its map through that pose to judge arrival
        world.reset(np.random.default_rng(seeds["evaluation"]))
        start = world.pose
        x, y = request.point
        c, s = np.cos(start[2]), np.sin(start[2])
        in_map = (float(start[0] + c * x - s * y), float(start[1] + s * x + c * y))
        radius = _moved_goal(world, agent_config.world.type, in_map, flag)
        goal = odometry_goal(memory, nodes, np.array(request.point), radius)
    planner = ReliableEdgePlanner(
        edge_table(memory, nodes),
        goal.destinations,
        threshold=settings.threshold,
        min_tries=settings.min_tries,
        prior_weight=settings.prior_weight,
    )
    observation = world.reset(rng)
    outcome = navigate(agent, planner, goal, observation, nodes=nodes)
    return {"run": run, "nodes": nodes.n_nodes, **outcome}


def _goal_scans(world: World, request: GoalRequest, flag: str) -> np.ndarray:
    """The goal image: the world observes at the goal pose, at each heading."""
    headings = PANORAMA_DEG if request.heading_deg is None else (request.heading_deg,)
    scans = []
    for heading in headings:
        pose = np.array([*request.point, np.radians(heading)])
        try:
            scans.append(world.place(pose))
        except SoptaError as exc:
            raise SoptaError(f"sopta plan {flag}: {exc}") from None
    return np.stack(scans)


def _plan_by_pose(
    agent: Agent,
    causal_map: Any,
    request: GoalRequest,
    radius: float,
    rng: np.random.Generator,
    run: int,
) -> dict[str, Any]:
    """The diagnostic: destinations by the mean simulator pose of each state, the exact
    expected-cost plan over every tried edge, the run's initiation rules."""
    world, options = agent.world, agent.options
    centre = np.asarray(request.point, dtype=np.float64)
    planner = CausalMapPlanner(causal_map, centre, radius)
    observation = world.reset(rng)
    ctx = OptionContext(world, agent.features, 1.0, observation)
    here = agent.locate(ctx)
    for rule in agent.initiation:
        rule.reset()
    start = here
    decisions = 0
    stuck = False
    while not ctx.done:
        option = planner.choose(here, agent.offered(here))
        if option < 0:
            stuck = True  # the map knows no option from here
            break
        ctx.begin_option()
        options[option].execute(ctx)
        decisions += 1
        before, here = here, agent.locate(ctx, option)
        for rule in agent.initiation:
            rule.update(before, option, here)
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


def plan_store(
    store: ResultsStore,
    request: GoalRequest,
    *,
    condition: str | None = None,
    registry: Registry | None = None,
    settings: PlannerSettings = PlannerSettings(),
) -> dict[str, Any]:
    meta, config_dir = recorded_experiment(store, "sopta plan")
    registry = registry or get_registry(meta["config"].get("plugins"))
    resolved = meta["config"]["conditions_resolved"]
    chosen = conditions_with_options(resolved, condition, store.root)
    report: dict[str, Any] = {
        "experiment": meta["experiment"],
        "goal": [float(request.point[0]), float(request.point[1])],
        "goal_by": request.kind,
        "goal_heading_deg": request.heading_deg,
        "planner": (
            "expected cost over every tried edge (diagnostic)"
            if request.kind == "pose"
            else {
                "reliable_edges": True,
                "threshold": settings.threshold,
                "min_tries": settings.min_tries,
                "prior_weight": settings.prior_weight,
                "odometry_cell_m": settings.odometry_cell,
            }
        ),
        "conditions": {},
    }
    for name in chosen:
        runs = [
            plan_run(
                store,
                registry,
                name,
                run,
                request,
                config_dir=config_dir,
                seed=int(meta["config"]["seed"]),
                settings=settings,
            )
            for run in range(int(meta["config"]["runs"]))
            if store.run_done(name, run) and (store.run_dir(name, run) / "causal_map.npz").is_file()
        ]
        if not runs:
            raise SoptaError(f"{store.root}: condition {name!r} has no complete run with a map")
        reached = [r for r in runs if r["reached_goal"]]
        pooled: dict[str, Any] = {
            "runs": len(runs),
            "reached_goal": len(reached) / len(runs),
            "decisions": float(np.median([r["decisions"] for r in reached])) if reached else None,
            "steps": float(np.median([r["steps"] for r in reached])) if reached else None,
        }
        if request.kind != "pose":
            expected = [r["expected_steps"] for r in runs if r["expected_steps"] is not None]
            pooled["expected_steps"] = float(np.median(expected)) if expected else None
            pooled["runs_with_a_plan"] = len(expected)
            pooled["runs_whose_prediction_failed"] = sum(
                1 for r in runs if r["prediction_failures"] > 0
            )
        report["conditions"][name] = {"runs": runs, "pooled": pooled}
    return dict(finite_json(report))


def _point(text: str, flag: str, *, heading: bool = False) -> tuple[float, ...]:
    parts = text.split(",")
    shape = "X,Y[,DEG]" if heading else "X,Y"
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) not in ((2, 3) if heading else (2,)):
        raise SoptaError(f"{flag} {text!r}: expected {shape} in metres, e.g. {flag} 9.5,5")
    if not all(np.isfinite(values)):
        raise SoptaError(f"{flag} {text!r}: coordinates must be finite numbers")
    return values


def goal_request(
    *,
    goal: str | None = None,
    goal_by: str | None = None,
    goal_scan: str | None = None,
    goal_odometry: str | None = None,
) -> GoalRequest:
    """The goal from the command line's flags (exactly one way of giving it)."""
    given = [g for g in (goal, goal_scan, goal_odometry) if g is not None]
    if len(given) != 1:
        raise SoptaError(
            "sopta plan: give the goal one way: --goal-scan X,Y[,DEG] (a scan taken there), "
            "--goal-odometry X,Y (in the robot's odometry frame) or --goal X,Y --goal-by pose "
            "(a diagnostic: destinations by the simulator's pose)"
        )
    if goal is not None:
        if goal_by != "pose":
            raise SoptaError(
                "sopta plan --goal X,Y: add --goal-by pose (destinations by the simulator's "
                "pose, a diagnostic no robot has), or give the goal as the robot knows it: "
                "--goal-scan X,Y or --goal-odometry X,Y"
            )
        x, y = _point(goal, "--goal")
        return GoalRequest("pose", (x, y))
    if goal_by is not None:
        raise SoptaError("sopta plan: --goal-by goes with --goal X,Y only")
    if goal_scan is not None:
        values = _point(goal_scan, "--goal-scan", heading=True)
        return GoalRequest("scan", (values[0], values[1]), values[2] if len(values) == 3 else None)
    assert goal_odometry is not None
    x, y = _point(goal_odometry, "--goal-odometry")
    return GoalRequest("odometry", (x, y))


def plan_cli(
    directory: Path,
    request: GoalRequest,
    *,
    condition: str | None = None,
    as_json: bool = False,
    settings: PlannerSettings = PlannerSettings(),
) -> int:
    report = plan_store(ResultsStore(directory), request, condition=condition, settings=settings)
    if as_json:
        print(json.dumps(report, indent=2))
        return 0
    for name, entry in report["conditions"].items():
        pooled = entry["pooled"]
        text = (
            f"{name}: planning to {request.label} reached the goal in "
            f"{sum(r['reached_goal'] for r in entry['runs'])} of {pooled['runs']} runs"
        )
        if pooled["decisions"] is not None:
            text += f", median {pooled['decisions']:.0f} decisions / {pooled['steps']:.0f} steps"
        print(text)
        for run in entry["runs"]:
            outcome = "goal" if run["reached_goal"] else ("stuck" if run["stuck"] else "no goal")
            line = (
                f"  run {run['run']:3d}: {outcome}, {run['decisions']} decisions, "
                f"{run['steps']} steps"
            )
            if request.kind != "pose":
                expected = run["expected_steps"]
                line += (
                    f" (plan expected {expected:.0f}" if expected is not None else " (no plan"
                ) + f", {run['prediction_failures']} prediction failures)"
            print(line)
    return 0
