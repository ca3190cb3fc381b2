"""Goals the robot can know, and where on its causal map they are.

Image-goal navigation gives a goal as what the robot would see there; a robot also knows its
own odometry. So a goal is

- a **scan** taken at the goal (the world observes once at the goal pose to make the goal
  image; with no heading given, four scans 90 degrees apart, a panorama, since the laser
  sees 180 degrees): the destination is the node whose recorded views match it best (the
  least RMS range difference), and the last metres home on the scan (snapshot homing);
- a **position in the odometry frame** (dead reckoning from the episode's start): the
  destinations are the nodes with recorded arrivals within the goal radius of it (the node of
  the nearest arrival when none is), and the last metres home on the odometry.

Both read only the run's :class:`ArrivalMemory` (the robot's scans and odometry); the world's
reward and termination judge arrival. The simulator's pose is not used.
"""

from __future__ import annotations

import numpy as np

from .._base.errors import SoptaError
from .._runtime.interfaces import FloatArray
from .._runtime.memory import ArrivalMemory
from .._runtime.options import OptionContext
from .navigation import KnownGoal, Nodes, odometry_distance, scan_difference

__all__ = ["KnownGoal", "odometry_goal", "scan_goal"]


def _rms(scans: FloatArray, goal_scans: FloatArray) -> FloatArray:
    """RMS difference of every recorded scan (rows) from its nearest goal scan."""
    difference = scans[:, None, :] - goal_scans[None, :, :]
    return np.asarray(np.sqrt((difference**2).mean(axis=2)).min(axis=1))


def scan_goal(
    memory: ArrivalMemory,
    nodes: Nodes,
    goal_scans: FloatArray,
    *,
    near_factor: float = 2.0,
    ambiguity: float = 0.25,
    most: int = 8,
) -> KnownGoal:
    """The nodes of the recorded views that match ``goal_scans`` (``(k, dim)``) best: each
    kept view belongs to the node of the state it was seen in, at the odometry where it was
    seen; the destinations are the nodes whose best view is within ``1 + ambiguity`` times
    the best match of all (look-alike places: the planner tries them in turn, cheapest first,
    ruling out each where homing did not end the episode), at most ``most``.

    ``near``: the current view differs from the goal's by at most ``near_factor`` times the
    best match (or 0.1 m more, whichever is larger)."""
    goals = np.atleast_2d(np.asarray(goal_scans, dtype=np.float64))
    per_node: dict[int, float] = {}
    per_state: dict[int, float] = {}
    for state in range(memory.n_states + 1):
        scans = memory.scans(state)
        if len(scans) == 0:
            continue
        if scans.shape[1] != goals.shape[1]:
            raise SoptaError(
                f"goal scan: {goals.shape[1]} beams, but the run recorded views of {scans.shape[1]}"
            )
        rms = _rms(scans, goals)
        per_state[state] = float(rms.min())
        seen_at = memory.scan_odometry(state)
        for k, value in enumerate(rms.tolist()):
            node = nodes.goal_node if state == memory.goal_node else nodes.locate(state, seen_at[k])
            if node >= 0 and value < per_node.get(node, np.inf):
                per_node[node] = value
    if not per_node:
        raise SoptaError("goal scan: the run's memory holds no recorded views to match")
    ranked = sorted(per_node.items(), key=lambda item: item[1])
    match = ranked[0][1]
    chosen = [n for n, d in ranked if d <= (1.0 + ambiguity) * match][:most]
    cost = scan_difference(goals)
    gate = max(near_factor * match, match + 0.1)
    best_state = min(per_state, key=lambda s: per_state[s])
    return KnownGoal(
        "scan",
        tuple(chosen),
        cost,
        lambda ctx: cost(ctx) <= gate,
        {
            "match_rms_m": match,
            "near_rms_m": gate,
            "matched_state": int(best_state),
            "matched_at_goal": bool(best_state == memory.goal_node),
            "look_alikes": len(chosen),
        },
    )


def odometry_goal(
    memory: ArrivalMemory,
    nodes: Nodes,
    goal: FloatArray,
    radius: float,
    *,
    near: float = 1.5,
    share: float = 0.5,
) -> KnownGoal:
    """The nodes at least ``share`` of whose recorded arrivals lie within ``radius`` of
    ``goal`` (x, y in the odometry frame); where none does, the node with the largest such
    share, or the node of the nearest arrival when no arrival is within ``radius``.
    ``near``: homing starts within this distance (metres, odometry) of the goal."""
    point = np.asarray(goal, dtype=np.float64)[:2]
    _, _, _, _, odometry = memory.table()
    if len(odometry) == 0:
        raise SoptaError("goal odometry: the run's memory holds no arrivals")
    node = nodes.rows
    distance = np.hypot(*(odometry[:, :2] - point).T)
    inside = distance <= radius
    arrivals = np.bincount(node, minlength=nodes.n_nodes).astype(np.float64)
    within = np.bincount(node[inside], minlength=nodes.n_nodes).astype(np.float64)
    fraction = within / np.maximum(arrivals, 1.0)
    if (fraction >= share).any():
        chosen = np.flatnonzero(fraction >= share)
        destinations = tuple(int(n) for n in chosen[np.argsort(-fraction[chosen], kind="stable")])
    elif inside.any():
        destinations = (int(np.argmax(fraction)),)
    else:
        destinations = (int(node[int(np.argmin(distance))]),)
    reach = max(float(near), float(radius))

    def is_near(ctx: OptionContext) -> bool:
        return bool(np.hypot(*(ctx.odometry[:2] - point)) <= reach)

    return KnownGoal(
        "odometry",
        destinations,
        odometry_distance(point, lead=0.5 * radius),
        is_near,
        {
            "arrivals_within_radius": int(inside.sum()),
            "nearest_arrival_m": float(distance.min()),
            "destination_share": float(fraction[list(destinations)].max()),
        },
    )
