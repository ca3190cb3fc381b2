"""Planning on a causal map: going where the agent was never rewarded for going.

The paper's future work: "Once the destination states are identified, navigation could proceed
by planning, rather than policy learning." Given a run's causal map and a new goal position,

1. where the goal is reached: the distinctive states whose mean position (where options ended
   in them) is within the goal radius of it, and the executions (s, o) -> s' whose path, taken
   as the segment from s's mean position to the mean position where they ended, passes within
   the radius (options move straight or turn in place); when there are neither, the state
   nearest the goal;
2. the plan: the expected number of primitive steps from each state until the goal is reached,
   by value iteration on the map's SMDP (T(s, o, s') from the counts, k(s, o) the mean
   duration, G(s, o, s') = 1 for an execution that passes the goal):

       C(s) = 0                                                        s a destination
       C(s) = min_o [ k(s, o) + sum_s' T(s, o, s') (1 - G(s, o, s')) C(s') ]   otherwise

   (an option that sometimes ends where it started pays for its self-loops through
   T(s, o, s) C(s); options never tried from s are not offered);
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

#: the cost (primitive steps) of a state from which the map knows no way to a destination
_UNREACHABLE = 1e6


@dataclass(frozen=True)
class Plan:
    """What the planner knows for one goal.

    Attributes:
        destinations: the states it plans to.
        cost: expected primitive steps from each state to a destination (inf: unreachable in
            the map).
        choice: the option of least expected cost in each state (-1: none known).
        approach: in a destination, the option whose recorded outcomes end nearest the goal
            (-1: none).
    """

    destinations: tuple[int, ...]
    cost: FloatArray
    choice: np.ndarray
    approach: np.ndarray


class CausalMapPlanner:
    """Shortest expected path in primitive steps on a causal map, to a position in the world.

    Args:
        causal_map: the run's map.
        goal: (x, y) of the new goal.
        radius: the states whose mean position is within this distance of the goal are the
            destinations (the nearest state when none is).
        sweeps: the most value-iteration sweeps.
    """

    def __init__(
        self, causal_map: CausalMap, goal: FloatArray, radius: float, *, sweeps: int = 500
    ) -> None:
        self.map = causal_map
        self.goal = np.asarray(goal, dtype=np.float64)
        self.radius = float(radius)
        self.plan = self._plan(sweeps)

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

    def _plan(self, sweeps: int) -> Plan:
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
        # a state the map cannot lead to a destination from costs _UNREACHABLE steps: value
        # iteration from there, downwards, converges to the expected steps of the best options
        cost = np.full(n_states, _UNREACHABLE)
        cost[list(destinations)] = 0.0
        q = np.full((n_states, n_options), np.inf)
        for _ in range(sweeps):
            q = duration + transition @ cost  # untried pairs stay at inf
            new = np.minimum(q.min(axis=1), _UNREACHABLE)
            new[list(destinations)] = 0.0
            converged = np.allclose(new, cost, rtol=0.0, atol=1e-9)
            cost = new
            if converged:
                break
        q = duration + transition @ cost
        choice = np.where(np.isfinite(q.min(axis=1)), q.argmin(axis=1), -1)
        self._q = q
        cost = np.where(cost >= _UNREACHABLE, np.inf, cost)
        return Plan(destinations, cost, choice.astype(np.int64), approach)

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


def _segment_distances(start: FloatArray, ends: FloatArray, point: FloatArray) -> FloatArray:
    """Distance from ``point`` to each segment ``start -> ends[i]`` (ends: (m, 2))."""
    ends = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
    direction = ends - start
    length2 = np.einsum("ij,ij->i", direction, direction)
    along = np.where(length2 > 0, (point - start) @ direction.T / np.maximum(length2, 1e-300), 0.0)
    closest = start + np.clip(along, 0.0, 1.0)[:, None] * direction
    return np.hypot(*(closest - point).T)
