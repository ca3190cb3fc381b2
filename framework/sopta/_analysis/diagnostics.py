"""Diagnostics of the abstractions: are the learned features a good map of the sensations, and
are the distinctive states distinctive?

The paper argues that options help because "moving between perceptually distinctive regions and
hill-climbing to distinctive states reduces positional uncertainty, and thus reduces the
uncertainty in action". Each function here measures one part of that claim from what a run
recorded; ``sopta inspect`` prints them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._runtime.causal_map import CausalMap
from .._runtime.interfaces import FeatureLearner, World

__all__ = [
    "FeatureQuality",
    "GreedyLoop",
    "OptionStatistics",
    "feature_quality",
    "goal_share_per_block",
    "greedy_loop",
    "option_statistics",
]


# -- features --------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class FeatureQuality:
    """How well the prototypes represent what the sensor sees anywhere in the world.

    Attributes:
        samples: sensations probed, at uniformly random free poses.
        quantization_error: mean distance from each probed sensation to its winner's prototype.
        units_used: share of the units that win at least one probed sensation.
    """

    samples: int
    quantization_error: float
    units_used: float


def feature_quality(
    world: World, features: FeatureLearner, rng: np.random.Generator, samples: int = 2000
) -> FeatureQuality:
    """Probe the features at ``samples`` random free poses of ``world`` (which is left placed
    at the last of them, outside any episode)."""
    sensations = np.stack([world.place(world.sample_free_pose(rng)) for _ in range(samples)])
    winners = features.winners(sensations)
    return FeatureQuality(
        samples=samples,
        quantization_error=features.quantization_error(sensations),
        units_used=len(np.unique(winners)) / max(1, features.n_units),
    )


# -- training --------------------------------------------------------------------------------
def goal_share_per_block(reached_goal: np.ndarray, block: int) -> list[float]:
    """Share of the episodes of each block of ``block`` training episodes that reached the
    goal (the last block may be shorter)."""
    flags = np.asarray(reached_goal, dtype=bool)
    return [float(flags[i : i + block].mean()) for i in range(0, len(flags), block)]


# -- the greedy episode ----------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class GreedyLoop:
    """A greedy episode that ended in a cycle: from decision ``start`` on it repeats the same
    ``period`` (state, option) decisions, from the same poses, until the step cap.

    Attributes:
        start: index of the first decision of the cycle.
        period: number of decisions in the cycle (1: an option that returns to where it started).
        states, options: the cycle's decisions.
        pose: the pose where the cycle starts.
        repeats: how many times the cycle ran.
    """

    start: int
    period: int
    states: tuple[int, ...]
    options: tuple[str, ...]
    pose: tuple[float, float, float]
    repeats: int

    def as_dict(self) -> dict[str, Any]:
        return {
            "start": self.start,
            "period": self.period,
            "states": list(self.states),
            "options": list(self.options),
            "pose": list(self.pose),
            "repeats": self.repeats,
        }


def greedy_loop(
    winners: Sequence[int],
    options: Sequence[str],
    starts: Sequence[Sequence[float]],
    *,
    max_period: int = 20,
    tolerance: float = 1e-6,
) -> GreedyLoop | None:
    """The cycle a greedy episode ended in, or None if its last decisions do not repeat.

    A deterministic world and a memoryless greedy policy loop for ever once a decision repeats
    from the same pose; the shortest period whose (winner, option, start pose) sequence repeats
    at least twice at the end of the episode is reported, with the first decision of it.
    """
    n = len(options)
    poses = np.asarray(starts, dtype=np.float64).reshape(n, -1) if n else np.zeros((0, 3))
    keys = list(zip(winners[:n], options, strict=True))

    def same(i: int, j: int) -> bool:
        return keys[i] == keys[j] and bool(np.allclose(poses[i], poses[j], atol=tolerance))

    for period in range(1, max_period + 1):
        if n < 2 * period:
            break
        if not all(same(n - 1 - i, n - 1 - i - period) for i in range(period)):
            continue
        start = n - period
        while start > 0 and same(start - 1, start - 1 + period):
            start -= 1
        cycle = range(start, start + period)
        pose = poses[start]
        return GreedyLoop(
            start=start,
            period=period,
            states=tuple(int(keys[i][0]) for i in cycle),
            options=tuple(str(keys[i][1]) for i in cycle),
            pose=(float(pose[0]), float(pose[1]), float(pose[2])) if len(pose) >= 3 else (0, 0, 0),
            repeats=(n - start) // period,
        )
    return None


# -- the options -----------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class OptionStatistics:
    """Are the distinctive states distinctive? Measured on a run's causal map.

    Attributes:
        executions: option executions that ended in a distinctive state (not at the goal, not
            cut by the step cap).
        transitions: distinct (state, option) -> next state seen.
        self_loop_share: share of them that ended in the state they started from.
        top_outcome_share: share of them whose next state was the most frequent next state of
            their (state, option) pair: 1 when every option is deterministic at the level of
            states.
        position_std_median: median over states (reached at least ``min_count`` times) of the
            spread ``sqrt(var x + var y)`` of the positions where options ended in the state, m.
        heading_std_median: the same for the circular standard deviation of the heading, rad.
        states: per state: state, count, mean position, position_std, heading_std.
        pairs: per (state, option) tried: executions, the most frequent next state, its share.
    """

    executions: int
    transitions: int
    self_loop_share: float | None
    top_outcome_share: float | None
    position_std_median: float | None
    heading_std_median: float | None
    states: list[dict[str, Any]]
    pairs: list[dict[str, Any]]


def option_statistics(causal_map: CausalMap, *, min_count: int = 5) -> OptionStatistics:
    executions = loops = top = transitions = 0
    pairs: list[dict[str, Any]] = []
    for s in range(causal_map.n_states):
        for o in range(causal_map.n_options):
            outcome = causal_map.outcomes(s, o)
            n = int(outcome.count.sum())
            if n == 0:
                continue
            executions += n
            transitions += len(outcome.next_state)
            top += int(outcome.count[0])
            loops += int(outcome.count[outcome.next_state == s].sum())
            pairs.append(
                {
                    "state": s,
                    "option": o,
                    "executions": n,
                    "top_next_state": int(outcome.next_state[0]),
                    "top_share": float(outcome.count[0] / n),
                }
            )
    states: list[dict[str, Any]] = []
    for s in range(causal_map.n_states):
        poses = causal_map.state_poses(s)
        if poses is None:
            continue
        states.append(
            {
                "state": s,
                "count": poses.count,
                "mean_position": [float(v) for v in poses.mean_position],
                "position_std": poses.position_std,
                "heading_std": poses.heading_std,
            }
        )
    spread = [d for d in states if d["count"] >= min_count]
    return OptionStatistics(
        executions=executions,
        transitions=transitions,
        self_loop_share=loops / executions if executions else None,
        top_outcome_share=top / executions if executions else None,
        position_std_median=float(np.median([d["position_std"] for d in spread]))
        if spread
        else None,
        heading_std_median=float(np.median([d["heading_std"] for d in spread])) if spread else None,
        states=states,
        pairs=pairs,
    )
