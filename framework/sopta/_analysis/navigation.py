"""Navigation on a causal map: plan over the edges that hold, replan when one does not.

PRM-RL (Faust et al., ICRA 2018) plans only over the edges of its roadmap whose local policy
was measured to succeed reliably, and replans when one fails; Sparse graphical memory (Emmons
et al., NeurIPS 2020) removes the edges that fail when tried. On sopta's causal map an *edge*
is a (state, option) pair, its *planned next state* the most frequent outcome the map recorded
for it (the task's goal, node GOAL, when executions of the pair ended the episode there), and
its *measured success* the share of its executions that reached that state.

:class:`ReliableEdgePlanner`:

1. keeps an edge only where its success is at least ``threshold`` (and it was tried at least
   ``min_tries`` times); an edge's cost is its mean primitive steps divided by its success
   (the expected steps if every failure cost the edge's steps again);
2. plans the cheapest path of kept edges to the destinations from every state (a vectorised
   Bellman-Ford over the few hundred nodes: C(d) = 0 at a destination, C(s) = min_o cost(s, o)
   + C(target(s, o)));
3. learns each edge's success when it is tried: the map's share counts as ``prior_weight``
   executions, each try as one, so an edge that fails when tried drops below the threshold
   (demoted) and one that holds stays; after every option whose outcome differs from the plan
   it replans, and says so.

Where no kept edge leads to a destination, it falls back to the expected-cost plan over every
tried edge (exact policy iteration, :mod:`.planning`), and counts those decisions.

The destinations come from a goal the robot can know (:mod:`.goals`): a scan taken at the goal
or a position in its odometry frame; the simulator's pose is a labelled diagnostic.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._base.errors import SoptaError
from .._runtime.agent import Agent
from .._runtime.interfaces import FloatArray
from .._runtime.memory import ArrivalMemory
from .._runtime.options import OptionContext
from .planning import _policy_iteration

__all__ = [
    "EdgeTable",
    "Homing",
    "KnownGoal",
    "OdometryNodes",
    "ReliableEdgePlanner",
    "StateNodes",
    "edge_table",
    "navigate",
]


@dataclass(frozen=True)
class EdgeTable:
    """The map's (state, option) edges over ``n_nodes`` nodes (states, then GOAL).

    Attributes:
        counts: ``(n_nodes, n_options, n_nodes)`` executions of (s, o) that ended in each node
            (GOAL: ended the episode at the task's goal).
        steps: ``(n_nodes, n_options, n_nodes)`` their mean primitive steps (0 where none).
    """

    counts: FloatArray
    steps: FloatArray

    @property
    def n_nodes(self) -> int:
        return int(self.counts.shape[0])

    @property
    def n_options(self) -> int:
        return int(self.counts.shape[1])


class StateNodes:
    """The planner's nodes are the learner's states (winners, or a place model's places),
    then GOAL."""

    def __init__(self, memory: ArrivalMemory) -> None:
        self.n_nodes = memory.n_states + 1
        self.goal_node = memory.n_states
        _, _, end, _, odometry = memory.table()
        #: the node of every recorded arrival
        self.rows = end
        self.goal_centre = _goal_centre(end == memory.goal_node, odometry)

    def locate(self, state: int, odometry: FloatArray, usable: np.ndarray | None = None) -> int:
        """The node of the robot at ``state`` with odometry ``odometry`` (-1 where it is
        not ``usable``)."""
        if not 0 <= state < self.goal_node or (usable is not None and not usable[state]):
            return -1
        return int(state)


class OdometryNodes:
    """The planner's nodes are (state, odometry cell) pairs, then GOAL: a state split by
    where, in the robot's odometry (dead reckoning from the episode's start), options ended
    in it, on a grid of ``cell`` metres (the hybrid SSH's answer to aliasing: a view is told
    apart by the motion that led to it). The robot is located in the cell of its odometry,
    or, where its state was never reached there, in the nearest cell where it was."""

    def __init__(self, memory: ArrivalMemory, cell: float) -> None:
        if not cell > 0:
            raise SoptaError(f"OdometryNodes: cell must be > 0 metres, got {cell}")
        self.cell = float(cell)
        _, _, end, _, odometry = memory.table()
        goal = end == memory.goal_node
        keys = np.stack([end, *np.floor(odometry[:, :2] / self.cell).astype(np.int64).T], axis=1)
        keys[goal, 1:] = 0  # one GOAL node
        unique, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        places = unique[:, 0] != memory.goal_node
        # renumber: the places first, then GOAL
        order = np.concatenate([np.flatnonzero(places), np.flatnonzero(~places)])
        renumber = np.empty(len(unique), dtype=np.int64)
        renumber[order] = np.arange(len(unique))
        self.rows = renumber[inverse]
        n_places = int(places.sum())
        self.goal_node = n_places
        self.n_nodes = n_places + 1
        self.state = unique[order[:n_places], 0]
        self._index = {
            tuple(int(v) for v in unique[k]): int(renumber[k])
            for k in range(len(unique))
            if places[k]
        }
        total = np.zeros((self.n_nodes, 2))
        number = np.zeros(self.n_nodes)
        np.add.at(total, self.rows, odometry[:, :2])
        np.add.at(number, self.rows, 1.0)
        #: the mean odometry (x, y) of each node's arrivals
        self.centres = total / np.maximum(number, 1.0)[:, None]
        self.goal_centre = _goal_centre(goal, odometry)

    def locate(self, state: int, odometry: FloatArray, usable: np.ndarray | None = None) -> int:
        """The node of ``state`` at ``odometry``: its cell's, else the nearest of the state's
        nodes (of any state's where it has none), among ``usable`` nodes when given."""
        x, y = (int(v) for v in np.floor(np.asarray(odometry[:2]) / self.cell))
        node = self._index.get((int(state), x, y))
        if node is not None and (usable is None or usable[node]):
            return node
        allowed = (
            np.ones(self.goal_node, dtype=bool) if usable is None else usable[: self.goal_node]
        )
        same = np.flatnonzero((self.state == state) & allowed)
        pool = same if len(same) else np.flatnonzero(allowed)
        if len(pool) == 0:
            return -1
        distance = np.hypot(*(self.centres[pool] - np.asarray(odometry[:2])).T)
        return int(pool[int(np.argmin(distance))])


Nodes = StateNodes | OdometryNodes


def _goal_centre(at_goal: np.ndarray, odometry: FloatArray) -> FloatArray | None:
    """Where, in the odometry, the task's reward ended episodes (mean x, y; None: never)."""
    return np.asarray(odometry[at_goal, :2].mean(axis=0)) if at_goal.any() else None


def edge_table(memory: ArrivalMemory, nodes: Nodes) -> EdgeTable:
    """The edges between ``nodes`` that the memory's episodes took: each arrival after the
    first of its episode is an execution from the node of the arrival before it."""
    _, option, _, steps, _ = memory.table()
    node = nodes.rows
    n, m = nodes.n_nodes, memory.n_options
    counts = np.zeros((n, m, n))
    total = np.zeros((n, m, n))
    moved = np.flatnonzero(option != ArrivalMemory.START)
    moved = moved[moved > 0]
    before = node[moved - 1]
    np.add.at(counts, (before, option[moved], node[moved]), 1.0)
    np.add.at(total, (before, option[moved], node[moved]), steps[moved].astype(np.float64))
    return EdgeTable(counts, total / np.maximum(counts, 1.0))


@dataclass(frozen=True)
class KnownGoal:
    """A goal as the robot knows it.

    Attributes:
        kind: ``"scan"`` or ``"odometry"``.
        destinations: the nodes where it is (a state, or the memory's GOAL node).
        cost: what homing descends (sensed from the context).
        near: the robot's own test, in a destination, that it is at the goal's one and not at
            a look-alike elsewhere (homing starts only then).
        detail: what the choice of destinations measured (JSON-able).
    """

    kind: str
    destinations: tuple[int, ...]
    cost: Callable[[OptionContext], float]
    near: Callable[[OptionContext], bool]
    detail: dict[str, Any] = field(default_factory=dict)


@dataclass
class Decision:
    """One option the navigator took: from ``state``, which ``option``, where the plan said
    it would lead (``planned``, -1 when it followed the fallback) and where it led."""

    state: int
    option: int
    planned: int
    reached: int
    steps: int
    fallback: bool

    @property
    def held(self) -> bool:
        return self.planned < 0 or self.planned == self.reached


@dataclass
class _Tried:
    """What acting measured of the edges: tries and successes per (s, o)."""

    tries: FloatArray
    successes: FloatArray


class ReliableEdgePlanner:
    """Plans over the causal map's reliable edges to ``destinations``; replans after every
    option whose outcome differs from the plan (see the module docstring).

    Args:
        table: the map's edges (:func:`edge_table`).
        destinations: nodes where the goal is (a state, or GOAL).
        threshold: the least measured success of a kept edge.
        min_tries: the fewest executions in the map of a kept edge.
        prior_weight: how many tries the map's share counts as, against what acting measures.
    """

    def __init__(
        self,
        table: EdgeTable,
        destinations: Sequence[int],
        *,
        threshold: float = 0.7,
        min_tries: int = 2,
        prior_weight: float = 4.0,
    ) -> None:
        if not 0.0 < threshold <= 1.0:
            raise SoptaError(f"ReliableEdgePlanner: threshold must be in (0, 1], got {threshold}")
        if min_tries < 1 or prior_weight <= 0:
            raise SoptaError(
                f"ReliableEdgePlanner: min_tries >= 1 and prior_weight > 0 needed, got "
                f"{min_tries}, {prior_weight}"
            )
        self.table = table
        n, m = table.n_nodes, table.n_options
        self.destinations = tuple(sorted({int(d) for d in destinations}))
        if not self.destinations or not all(0 <= d < n for d in self.destinations):
            raise SoptaError(
                f"ReliableEdgePlanner: destinations {list(destinations)} are not nodes 0..{n - 1}"
            )
        self.threshold = float(threshold)
        self.min_tries = int(min_tries)
        self.prior_weight = float(prior_weight)
        total = table.counts.sum(axis=2)
        self._total = total
        #: the planned next node of each (s, o): its most frequent outcome (-1: never tried)
        self.target = np.where(total > 0, table.counts.argmax(axis=2), -1).astype(np.int64)
        rows, cols = np.indices((n, m))
        hits = table.counts[rows, cols, np.maximum(self.target, 0)]
        self.map_success = np.where(total > 0, hits / np.maximum(total, 1.0), 0.0)
        self.edge_steps = np.where(
            total > 0, table.steps[rows, cols, np.maximum(self.target, 0)], np.inf
        )
        self._tried = _Tried(np.zeros((n, m)), np.zeros((n, m)))
        self.replans = 0
        self._excluded: frozenset[int] = frozenset()
        self.cost = self._plan(self.destinations)
        self._fallback_q = self._fallback()

    # -- what the edges are worth ------------------------------------------------------------
    @property
    def success(self) -> FloatArray:
        """Measured success of every edge: the map's share as ``min(prior_weight, executions)``
        tries, plus every try made while acting."""
        weight = np.minimum(self.prior_weight, self._total)
        return np.where(
            self._total + self._tried.tries > 0,
            (weight * self.map_success + self._tried.successes)
            / np.maximum(weight + self._tried.tries, 1e-12),
            0.0,
        )

    @property
    def reliable(self) -> np.ndarray:
        """The kept edges: success >= threshold and tried >= min_tries times in the map."""
        return (
            (self.target >= 0)
            & (self._total >= self.min_tries)
            & (self.success >= self.threshold - 1e-12)
        )

    def edge_cost(self) -> FloatArray:
        """Expected steps of each kept edge (inf for the others): mean steps / success."""
        success = self.success
        return np.where(self.reliable, self.edge_steps / np.maximum(success, 1e-12), np.inf)

    @property
    def has_edges(self) -> np.ndarray:
        """The nodes from which the map knows at least one option."""
        return np.asarray((self.target >= 0).any(axis=1))

    # -- planning ----------------------------------------------------------------------------
    def _plan(self, destinations: Sequence[int]) -> FloatArray:
        """C(s): the cheapest path of kept edges from each node to a destination (inf: none)."""
        n = self.table.n_nodes
        edge = self.edge_cost()
        target = np.maximum(self.target, 0)
        cost = np.full(n, np.inf)
        cost[list(destinations)] = 0.0
        for _ in range(n):
            through = (edge + cost[target]).min(axis=1)
            updated = np.minimum(cost, through)
            updated[list(destinations)] = 0.0
            if np.array_equal(updated, cost):
                break
            cost = updated
        return cost

    def _fallback(self) -> FloatArray:
        """Q over every tried edge (the expected cost to the destinations, exact policy
        iteration on the map's SMDP), used where no kept edge leads on."""
        total = self._total
        transition = self.table.counts / np.maximum(total, 1.0)[:, :, None]
        with np.errstate(invalid="ignore"):
            duration = np.where(
                total > 0,
                (self.table.counts * self.table.steps).sum(axis=2) / np.maximum(total, 1.0),
                np.inf,
            )
        solution = _policy_iteration(duration, transition, self.destinations, 1000)
        return np.asarray(solution.q)

    def expected_cost(self, node: int) -> float:
        """What the current plan expects from ``node`` to the goal, in primitive steps."""
        return float(self.cost[node]) if 0 <= node < len(self.cost) else float("inf")

    def path(self, node: int, limit: int = 200) -> list[tuple[int, int]]:
        """The planned (state, option) hops from ``node`` to a destination (empty: none)."""
        hops: list[tuple[int, int]] = []
        seen = set()
        while node not in self.destinations and node not in seen and len(hops) < limit:
            seen.add(node)
            option = self._best(node, None, self.cost)
            if option < 0:
                return []
            hops.append((node, option))
            node = int(self.target[node, option])
        return hops

    def _best(self, node: int, offered: np.ndarray | None, cost: FloatArray) -> int:
        row = self.edge_cost()[node] + cost[np.maximum(self.target[node], 0)]
        if offered is not None:
            row = np.where(offered, row, np.inf)
        if not np.isfinite(row).any():
            return -1
        return int(np.argmin(row))

    # -- acting ------------------------------------------------------------------------------
    def choose(
        self, node: int, offered: np.ndarray | None = None, *, not_here: bool = False
    ) -> tuple[int, int]:
        """The option to take in ``node`` among ``offered``, and the node the plan expects it
        to reach (-1 where the fallback chose it). ``not_here``: ``node`` is a destination
        the robot is not at (its twin elsewhere), so plan to the others. (-1, -1): the map
        knows no option from here."""
        if not 0 <= node < self.table.n_nodes:
            return -1, -1
        cost = self.cost
        if not_here and node in self.destinations:
            others = [d for d in self.destinations if d != node]
            if not others:
                return self._leave(node, offered), -1
            cost = self._plan(others)
        option = self._best(node, offered, cost)
        if option >= 0:
            return option, int(self.target[node, option])
        return self._fallback_choice(node, offered), -1

    def _leave(self, node: int, offered: np.ndarray | None) -> int:
        """At a destination's look-alike: the most reliable edge to another node (replanning
        from there leads back to the destination, perhaps to the right one of them)."""
        row = np.where(
            (self.target[node] >= 0) & (self.target[node] != node), self.success[node], -1.0
        )
        if offered is not None:
            row = np.where(offered, row, -1.0)
        return int(np.argmax(row)) if row.max() >= 0.0 else -1

    def _fallback_choice(self, node: int, offered: np.ndarray | None) -> int:
        row = np.array(self._fallback_q[node], dtype=np.float64)
        if offered is not None:
            row = np.where(offered, row, np.inf)
        if not np.isfinite(row).any():
            return -1
        return int(np.argmin(row))

    def rule_out(self, node: int) -> None:
        """The goal is not at destination ``node`` (the robot homed there and the world did
        not end the episode): plan to the other destinations from now on (while any is
        left)."""
        left = tuple(d for d in self.destinations if d != node)
        if left and len(left) < len(self.destinations):
            self.destinations = left
            self.cost = self._plan(self.destinations)
            self.replans += 1

    def observe(self, node: int, option: int, reached: int) -> bool:
        """``option`` from ``node`` ended in ``reached``: learn the edge's success; replan if
        the outcome differs from the plan. Returns whether the plan's prediction held."""
        planned = int(self.target[node, option]) if 0 <= node < self.table.n_nodes else -1
        if planned < 0:
            return True
        held = planned == reached
        self._tried.tries[node, option] += 1.0
        self._tried.successes[node, option] += float(held)
        if not held:
            self.cost = self._plan(self.destinations)
            self.replans += 1
        return held


class Homing:
    """The last metres: descend a cost the robot can sense, primitive by primitive.

    Snapshot homing (Zeil, Hofmann and Chahl 2003): the difference between the current view
    and a snapshot taken at the goal falls smoothly towards where the snapshot was taken. With
    no look-ahead the robot tries a primitive, senses, and keeps the move if the cost fell;
    otherwise it takes the inverse primitive back and tries the next. It keeps repeating the
    last primitive that helped, and never takes the inverse of the move it just kept. It stops
    when no primitive lowers the cost, after ``max_steps``, or when the world ends the episode
    (the world's termination says when the goal is reached).

    Args:
        cost: what is descended, read after every primitive (a function of the context).
        inverse: the primitive that undoes each primitive (None: cannot be undone).
        max_steps: the most primitive steps.
    """

    def __init__(
        self,
        cost: Callable[[OptionContext], float],
        inverse: Sequence[int | None],
        *,
        max_steps: int = 400,
    ) -> None:
        self.cost = cost
        self.inverse = list(inverse)
        self.max_steps = int(max_steps)

    def run(self, ctx: OptionContext) -> int:
        """Home from where the robot is; returns the primitive steps taken."""
        n = len(self.inverse)
        best = self.cost(ctx)
        kept: int | None = None
        rejected: set[int] = set()
        taken = 0
        while not ctx.done and taken < self.max_steps:
            order = ([kept] if kept is not None else []) + [a for a in range(n) if a != kept]
            candidates = [a for a in order if a not in rejected]
            if not candidates:
                break
            action = candidates[0]
            ctx.step(action)
            taken += 1
            if ctx.done:
                break
            now = self.cost(ctx)
            if not ctx.collided and now < best:
                best, kept = now, action
                back = self.inverse[action]
                rejected = {back} if back is not None else set()
                continue
            rejected.add(action)
            kept = None if kept == action else kept
            back = self.inverse[action]
            if not ctx.collided and back is not None and taken < self.max_steps:
                ctx.step(back)
                taken += 1
                best = self.cost(ctx)
        return taken


def scan_difference(goal_scans: FloatArray) -> Callable[[OptionContext], float]:
    """The snapshot-homing cost: the RMS difference (metres) of the current scan from the
    nearest of the goal's scans."""
    scans = np.atleast_2d(np.asarray(goal_scans, dtype=np.float64))

    def cost(ctx: OptionContext) -> float:
        return float(np.sqrt(((scans - ctx.observation) ** 2).mean(axis=1)).min())

    return cost


def odometry_distance(goal: FloatArray, lead: float) -> Callable[[OptionContext], float]:
    """The odometry-homing cost: the distance from the goal (x, y in the odometry frame) of
    the point ``lead`` metres ahead of where the odometry says the robot is, so that turning
    towards the goal lowers it as well as driving towards it."""
    target = np.asarray(goal, dtype=np.float64)[:2]

    def cost(ctx: OptionContext) -> float:
        x, y, theta = (float(v) for v in ctx.odometry[:3])
        return float(
            np.hypot(x + lead * np.cos(theta) - target[0], y + lead * np.sin(theta) - target[1])
        )

    return cost


def navigate(
    agent: Agent,
    planner: ReliableEdgePlanner,
    goal: KnownGoal,
    observation: FloatArray,
    *,
    nodes: Nodes,
    max_homings: int = 2,
    homing_steps: int = 400,
) -> dict[str, Any]:
    """One episode from the world's current start (``observation``: its first sensation) to
    ``goal`` by ``planner``, with the agent's features, options, place model and initiation
    rules, learning nothing but the edges' success. Returns what happened, with the plan's
    expected cost and every decision whose outcome differed from the plan."""
    world, options = agent.world, agent.options
    ctx = OptionContext(world, agent.features, 1.0, observation)
    state = agent.locate(ctx)
    here = nodes.locate(state, ctx.odometry)
    goal_node = nodes.goal_node
    for rule in agent.initiation:
        rule.reset()
    inverse = [world.inverse_action(a) for a in range(world.n_actions)]
    homing = Homing(goal.cost, inverse, max_steps=homing_steps)
    start = here
    expected = planner.expected_cost(start)
    planned_path = planner.path(start)
    decisions: list[Decision] = []
    homings: dict[int, int] = {}
    start_destinations = planner.destinations
    ruled_out: set[int] = set()
    homed_steps = 0
    stuck = False
    while not ctx.done:
        at_destination = here in planner.destinations
        ruled_out.update(d for d in start_destinations if d not in planner.destinations)
        if at_destination and homings.get(here, 0) < max_homings and goal.near(ctx):
            homings[here] = homings.get(here, 0) + 1
            ctx.begin_option()
            homed_steps += homing.run(ctx)
            if ctx.done:
                break
            planner.rule_out(here)  # homed, and the world says this is not the goal
            if agent.places is None:
                state = ctx.winner
            here = nodes.locate(state, ctx.odometry)
            continue
        offered = agent.offered(state)
        option, planned = planner.choose(here, offered, not_here=at_destination)
        borrowed = -1
        if option < 0:
            # the map never left this node: act as from the nearest node of the same state
            # that it did leave (no plan holds here, so it is a fallback decision)
            borrowed = nodes.locate(state, ctx.odometry, planner.has_edges)
            if borrowed >= 0 and borrowed != here:
                option, _ = planner.choose(borrowed, offered)
                planned = -1
        if option < 0 and offered is not None:
            # every option the map knows from here is ruled out by the initiation rules: one
            # it does not know, that the rules offer
            option, planned = int(np.flatnonzero(offered)[0]), -1
        if option < 0:
            stuck = True  # the map knows no option from here
            break
        ctx.begin_option()
        options[option].execute(ctx)
        if ctx.steps == 0:
            raise SoptaError(f"option {options[option].name!r} ended without taking a step")
        left = state
        state = agent.locate(ctx, option)
        before, here = here, nodes.locate(state, ctx.odometry)
        if (
            planned == goal_node
            and not ctx.terminated
            and nodes.goal_centre is not None
            and np.hypot(*(ctx.odometry[:2] - nodes.goal_centre)) <= 1.0
        ):
            # where the task's reward used to end episodes (the goal has moved): the robot
            # knows the place by its odometry
            here = goal_node
        reached = goal_node if ctx.terminated else here
        if not ctx.terminated:
            planner.observe(before, option, reached)
        for rule in agent.initiation:  # the run's own rules, over its own states
            rule.update(left, option, state)
        decisions.append(Decision(before, option, planned, reached, ctx.steps, planned < 0))
    failed = [d for d in decisions if d.planned >= 0 and not d.held and d.reached != goal_node]
    return {
        "reached_goal": bool(ctx.terminated),
        "decisions": len(decisions),
        "steps": ctx.episode_steps,
        "stuck": stuck,
        "start_node": int(start),
        "destinations": list(planner.destinations),
        "expected_steps": float(expected) if np.isfinite(expected) else None,
        "planned_hops": len(planned_path),
        "prediction_failures": len(failed),
        "first_prediction_failure": (
            None
            if not failed
            else {
                "decision": decisions.index(failed[0]),
                "state": failed[0].state,
                "option": failed[0].option,
                "planned": failed[0].planned,
                "reached": failed[0].reached,
            }
        ),
        "replans": planner.replans,
        "fallback_decisions": sum(d.fallback for d in decisions),
        "homings": sum(homings.values()),
        "destinations_ruled_out": len(ruled_out),
        "homing_steps": homed_steps,
        "goal": goal.detail,
    }
