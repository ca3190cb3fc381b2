"""Planning on a causal map: going where the agent was never rewarded for going.

The paper's future work: "Once the destination states are identified, navigation could proceed
by planning, rather than policy learning." Given a run's causal map and a new goal position,

1. where the goal is reached: the distinctive states whose mean position (where options ended
   in them) is within the goal radius of it, and the executions (s, o) -> s' whose path, taken
   as the segment from s's mean position to the mean position where they ended, passes within
   the radius (options move straight or turn in place); when there are neither, the state
   nearest the goal;
2. the plan: the expected number of primitive steps from each state until the goal is reached,
   on the map's SMDP (T(s, o, s') from the counts, k(s, o) the mean duration, G(s, o, s') = 1
   for an execution that passes the goal):

       C(s) = 0                                                        s a destination
       C(s) = min_o [ k(s, o) + sum_s' T(s, o, s') (1 - G(s, o, s')) C(s') ]   otherwise

   (an option that sometimes ends where it started pays for its self-loops through
   T(s, o, s) C(s); options never tried from s are not offered). It is solved exactly, by
   policy iteration: each policy's costs are a linear solve, so an option that loops back 99%
   of the time costs k / 0.01, not what a fixed number of sweeps reached towards it. A state
   may also give up at a cost of ``_UNREACHABLE`` steps (the map knows no way on from it);
   the plan's ``cost`` is the expected steps only where its policy reaches the goal with
   probability 1 (``reach``), and ``converged`` says whether the iteration ended stable;
3. acting: from wherever the robot actually is, take the option of least expected cost to go
   -- replanning after every option is looking the new state up -- until the world says the
   goal was reached, the step cap cut the episode, or the robot is in a destination state;
   there the option whose recorded outcomes end nearest the goal finishes the approach.

The initiation rules the agent learned with (a looping option is not repeated from where it
looped) apply here too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._runtime.causal_map import CausalMap
from .._runtime.interfaces import FloatArray

__all__ = ["CausalMapPlanner", "Plan"]

#: the cost (primitive steps) of giving up in a state from which the map knows no way on
_UNREACHABLE = 1e6
#: a probability of reaching the goal this close to 1 is certainty (rounding of the solve)
_SURE = 1e-9
#: the relative change of cost that counts as an improvement (below: rounding)
_IMPROVES = 1e-12


@dataclass(frozen=True)
class Plan:
    """What the planner knows for one goal.

    Attributes:
        destinations: the states it plans to.
        cost: expected primitive steps from each state to the goal under the plan (inf where
            the plan does not reach it with probability 1: unreachable in the map, or a risk
            of ending where the map knows no way on).
        choice: the option of least expected cost in each state (-1: none known).
        approach: in a destination, the option whose recorded outcomes end nearest the goal
            (-1: none).
        reach: the probability that the plan reaches the goal from each state.
        converged: whether policy iteration ended with a stable policy whose costs satisfy
            the Bellman equation (when False, ``cost`` is not the expected steps).
        iterations: policy-iteration steps taken.
    """

    destinations: tuple[int, ...]
    cost: FloatArray
    choice: np.ndarray
    approach: np.ndarray
    reach: FloatArray
    converged: bool
    iterations: int


class CausalMapPlanner:
    """Shortest expected path in primitive steps on a causal map, to a position in the world.

    Args:
        causal_map: the run's map.
        goal: (x, y) of the new goal.
        radius: the states whose mean position is within this distance of the goal are the
            destinations (the nearest state when none is).
        max_iterations: the most policy-iteration steps (it usually needs a handful; when it
            runs out, the plan says ``converged=False``).
    """

    def __init__(
        self,
        causal_map: CausalMap,
        goal: FloatArray,
        radius: float,
        *,
        max_iterations: int = 1000,
    ) -> None:
        self.map = causal_map
        self.goal = np.asarray(goal, dtype=np.float64)
        self.radius = float(radius)
        self.plan = self._plan(max_iterations)

    # -- the plan --------------------------------------------------------------------------
    def _distances(self) -> dict[int, float]:
        """Distance from each reached state's mean position to the goal."""
        distance = {}
        for s in range(self.map.n_states):
            poses = self.map.state_poses(s)
            if poses is not None:
                distance[s] = float(np.hypot(*(poses.mean_position - self.goal)))
        return distance

    def _destinations(self) -> tuple[int, ...]:
        return tuple(s for s, d in self._distances().items() if d <= self.radius)

    def _nearest(self) -> tuple[int, ...]:
        distance = self._distances()
        return (min(distance, key=lambda s: distance[s]),) if distance else ()

    def _plan(self, max_iterations: int) -> Plan:
        n_states, n_options = self.map.n_states, self.map.n_options
        destinations: tuple[int, ...] = self._destinations()
        # T(s, o, s') and k(s, o) from the counts (an untried pair has no row); the part of
        # T whose executions pass the goal ends there: it is left out of the cost to go
        transition = np.zeros((n_states, n_options, n_states))
        duration = np.full((n_states, n_options), np.inf)
        approach = np.full(n_states, -1, dtype=np.int64)
        passing = False
        for s in range(n_states):
            nearest = np.inf
            here = self.map.state_poses(s)
            for o in range(n_options):
                outcome = self.map.outcomes(s, o)
                n = outcome.count.sum()
                if n == 0:
                    continue
                share = outcome.count / n
                if here is not None:
                    passes = (
                        _segment_distances(here.mean_position, outcome.mean_position, self.goal)
                        <= self.radius
                    )
                    passing |= bool(passes.any())
                    share = np.where(passes, 0.0, share)
                transition[s, o, outcome.next_state] = share
                duration[s, o] = float(outcome.count @ outcome.mean_steps) / n
                gap = np.hypot(*(outcome.mean_position - self.goal).T).min()
                if gap < nearest:
                    nearest, approach[s] = gap, o
        if not passing and not destinations:
            destinations = self._nearest()
        solution = _policy_iteration(duration, transition, destinations, max_iterations)
        self._q = solution.q
        q = solution.q
        choice = np.where(np.isfinite(q.min(axis=1)), q.argmin(axis=1), -1)
        cost = np.where(solution.reach >= 1.0 - _SURE, solution.value, np.inf)
        return Plan(
            destinations,
            cost,
            choice.astype(np.int64),
            approach,
            solution.reach,
            solution.converged,
            solution.iterations,
        )

    # -- acting ------------------------------------------------------------------------------
    def choose(self, state: int, offered: np.ndarray | None = None) -> int:
        """The option to take in ``state`` (-1 when the map knows none), among ``offered``."""
        if not 0 <= state < self.map.n_states:
            return -1
        if state in self.plan.destinations:
            option = int(self.plan.approach[state])
            if option >= 0 and (offered is None or offered[option]):
                return option
        row = self._q[state]
        if offered is not None:
            row = np.where(offered, row, np.inf)
        if not np.isfinite(row).any():
            return -1
        return int(np.argmin(row))


@dataclass(frozen=True)
class _Solution:
    value: FloatArray  # the planner's objective: expected steps, _UNREACHABLE per giving up
    q: FloatArray  # k(s, o) + sum_s' T(s, o, s') value(s') (inf: untried)
    reach: FloatArray  # the probability of reaching the goal under the policy
    converged: bool
    iterations: int


def _policy_iteration(
    duration: FloatArray,
    transition: FloatArray,
    destinations: tuple[int, ...],
    max_iterations: int,
) -> _Solution:
    """Solve C(s) = min(_UNREACHABLE, min_o [k(s, o) + sum_s' T(s, o, s') C(s')]) exactly.

    Policy iteration for a stochastic shortest path: the first policy gives up everywhere
    (proper: it ends at once), each step evaluates the policy by a linear solve and switches a
    state to an option only where that strictly lowers its cost. Every option lasts at least
    one step, so a policy that could cycle for ever costs infinitely much and is never chosen:
    every policy met is proper, its linear system regular, and the costs fall monotonically to
    the optimum in finitely many steps.
    """
    n_states = duration.shape[0]
    target = np.zeros(n_states, dtype=bool)
    target[list(destinations)] = True
    policy = np.full(n_states, -1, dtype=np.int64)  # -1: give up (or a destination)
    value = np.where(target, 0.0, _UNREACHABLE)
    q = duration + transition @ value
    converged = False
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        q = duration + transition @ value  # untried pairs stay at inf
        best = q.argmin(axis=1)
        best_q = q[np.arange(n_states), best]
        # what the policy pays now, by the same q (a linear solve's rounding is no improvement)
        current = np.where(policy >= 0, q[np.arange(n_states), np.maximum(policy, 0)], value)
        better = (
            ~target & (best != policy) & (best_q < current - _IMPROVES * np.maximum(1.0, current))
        )
        if not better.any():
            converged = True
            break
        policy = np.where(better, best, policy)
        evaluated = _evaluate(policy, duration, transition, target)
        if evaluated is None:
            break  # a singular system: the policy is not proper (zero-length options)
        value = evaluated
    q = duration + transition @ value
    bellman = np.where(target, 0.0, np.minimum(q.min(axis=1), _UNREACHABLE))
    converged = converged and bool(
        np.allclose(bellman, value, rtol=1e-9, atol=1e-9) and np.all(value >= 0.0)
    )
    reach = _reach(policy, transition, target)
    return _Solution(value, q, reach, converged, iterations)


def _evaluate(
    policy: np.ndarray, duration: FloatArray, transition: FloatArray, target: np.ndarray
) -> FloatArray | None:
    """The expected cost of following ``policy``: (I - T_pi) C = k_pi on the acting states."""
    acting = np.flatnonzero((policy >= 0) & ~target)
    value = np.where(target, 0.0, _UNREACHABLE)
    if acting.size == 0:
        return value
    moves = transition[acting, policy[acting]]  # (acting, n_states)
    rhs = duration[acting, policy[acting]] + moves @ value - moves[:, acting] @ value[acting]
    system = np.eye(acting.size) - moves[:, acting]
    try:
        solved = np.linalg.solve(system, rhs)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(solved)):
        return None
    value[acting] = solved
    return value


def _reach(policy: np.ndarray, transition: FloatArray, target: np.ndarray) -> FloatArray:
    """The probability of reaching the goal under ``policy``: a destination, or an execution
    that passes the goal (the share of T(s, o, .) the planner removed)."""
    reach = target.astype(np.float64)
    acting = np.flatnonzero((policy >= 0) & ~target)
    if acting.size == 0:
        return reach
    moves = transition[acting, policy[acting]]
    passing = 1.0 - moves.sum(axis=1)
    rhs = passing + moves[:, target].sum(axis=1)
    try:
        reach[acting] = np.linalg.solve(np.eye(acting.size) - moves[:, acting], rhs)
    except np.linalg.LinAlgError:
        reach[acting] = 0.0
    return np.clip(reach, 0.0, 1.0)


def _segment_distances(start: FloatArray, ends: FloatArray, point: FloatArray) -> FloatArray:
    """Distance from ``point`` to each segment ``start -> ends[i]`` (ends: (m, 2))."""
    ends = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
    direction = ends - start
    length2 = np.einsum("ij,ij->i", direction, direction)
    along = np.where(length2 > 0, (point - start) @ direction.T / np.maximum(length2, 1e-300), 0.0)
    closest = start + np.clip(along, 0.0, 1.0)[:, None] * direction
    return np.hypot(*(closest - point).T)
