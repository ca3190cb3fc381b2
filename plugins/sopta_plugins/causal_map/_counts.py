"""A tabular causal map: counts of (state, option) -> next state with their durations, rewards
and the poses reached.

Per recorded execution (s, o) -> (s', k, r, pose)::

    N(s, o, s') += 1          K(s, o, s') += k          R(s, o, s') += r
    X(s, o, s') += (x, y)     and the moments of the poses where s' was reached

so that T(s, o, s') = N(s, o, s') / sum_s' N(s, o, s'), the mean duration K / N and the mean
reward R / N are read off directly. An execution that reached the goal is counted apart (it has
no next distinctive state); one cut by the episode's step cap did not finish and only counts
towards ``cut``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sopta import (
    CausalMap,
    FloatArray,
    IntArray,
    OptionTransitions,
    Outcomes,
    SoptaError,
    StatePoses,
    arrays_like,
    load_state,
    save_state,
)

__all__ = ["TransitionCounts"]

_NAME = "transition_counts"
#: the largest table a file may ask for (states x options x states)
_MAX_CELLS = 50_000_000


class TransitionCounts(CausalMap):
    """Counts over ``n_states x n_options x n_states``.

    Args:
        n_states: number of distinctive states (the feature learner's ``max_units``).
        n_options: number of options.
    """

    def __init__(self, n_states: int, n_options: int) -> None:
        if n_states < 1 or n_options < 1:
            raise SoptaError(
                f"{_NAME}: needs at least one state and one option, got {n_states} and {n_options}"
            )
        if n_states * n_options * n_states > _MAX_CELLS:
            raise SoptaError(
                f"{_NAME}: {n_states} states x {n_options} options is too large a table"
            )
        self.n_states = int(n_states)
        self.n_options = int(n_options)
        shape = (self.n_states, self.n_options, self.n_states)
        self.count: IntArray = np.zeros(shape, dtype=np.int64)
        self.steps: FloatArray = np.zeros(shape)
        self.reward: FloatArray = np.zeros(shape)
        self.position: FloatArray = np.zeros((*shape, 2))
        self.goal_count: IntArray = np.zeros(shape[:2], dtype=np.int64)
        self.goal_steps: FloatArray = np.zeros(shape[:2])
        self.goal_reward: FloatArray = np.zeros(shape[:2])
        self.cut: IntArray = np.zeros(shape[:2], dtype=np.int64)
        # per reached state: n, sum x, sum y, sum x^2, sum y^2, sum cos, sum sin
        self.moments: FloatArray = np.zeros((self.n_states, 7))

    # -- recording ---------------------------------------------------------------------------
    def record(self, transitions: OptionTransitions) -> None:
        if len(transitions) == 0:
            return
        s = np.asarray(transitions.state, dtype=np.int64)
        o = np.asarray(transitions.option, dtype=np.int64)
        s2 = np.asarray(transitions.next_state, dtype=np.int64)
        for name, values, bound in (("state", s, self.n_states), ("option", o, self.n_options)):
            if values.min() < 0 or values.max() >= bound:
                raise SoptaError(f"{_NAME}: a {name} is outside 0..{bound - 1}")
        if s2.min() < 0 or s2.max() >= self.n_states:
            raise SoptaError(f"{_NAME}: a next state is outside 0..{self.n_states - 1}")
        k = np.asarray(transitions.steps, dtype=np.float64)
        r = np.asarray(transitions.reward, dtype=np.float64)
        pose = np.asarray(transitions.pose, dtype=np.float64)
        goal = np.asarray(transitions.terminated, dtype=bool)
        cut = np.asarray(transitions.truncated, dtype=bool) & ~goal
        done = ~goal & ~cut
        # sums by flat index with bincount: one pass each, no per-row Python (np.add.at is
        # several times slower, and this runs once per episode with up to 2000 rows)
        pair = s * self.n_options + o
        self._add(self.goal_count, pair[goal])
        self._add(self.goal_steps, pair[goal], k[goal])
        self._add(self.goal_reward, pair[goal], r[goal])
        self._add(self.cut, pair[cut])
        triple = pair[done] * self.n_states + s2[done]
        self._add(self.count, triple)
        self._add(self.steps, triple, k[done])
        self._add(self.reward, triple, r[done])
        x, y, theta = pose[done, 0], pose[done, 1], pose[done, 2]
        self._add(self.position[..., 0], triple, x)
        self._add(self.position[..., 1], triple, y)
        reached = s2[done]
        for column, values in enumerate((None, x, y, x * x, y * y, np.cos(theta), np.sin(theta))):
            self._add(self.moments[:, column], reached, values)

    @staticmethod
    def _add(table: np.ndarray, index: np.ndarray, weights: np.ndarray | None = None) -> None:
        """``table.flat[index] += weights`` (or += 1 per index), repeated indices summed."""
        if len(index) == 0:
            return
        sums = np.bincount(index, weights=weights, minlength=table.size)
        if table.flags.c_contiguous:
            table.reshape(-1)[:] += sums.astype(table.dtype, copy=False)
        else:  # a strided view (one column of the moments or positions)
            table[...] += sums.astype(table.dtype, copy=False).reshape(table.shape)

    # -- queries -----------------------------------------------------------------------------
    @property
    def executions(self) -> int:
        return int(self.count.sum() + self.goal_count.sum() + self.cut.sum())

    def outcomes(self, state: int, option: int) -> Outcomes:
        self._check(state, option)
        counts = self.count[state, option]
        seen = np.flatnonzero(counts)
        order = seen[np.argsort(-counts[seen], kind="stable")]
        n = counts[order].astype(np.float64)
        return Outcomes(
            state=int(state),
            option=int(option),
            next_state=order.astype(np.int64),
            count=counts[order].copy(),
            mean_steps=self.steps[state, option, order] / n if len(order) else np.zeros(0),
            mean_reward=self.reward[state, option, order] / n if len(order) else np.zeros(0),
            mean_position=(
                self.position[state, option, order] / n[:, None] if len(order) else np.zeros((0, 2))
            ),
            terminated=int(self.goal_count[state, option]),
        )

    def state_poses(self, state: int) -> StatePoses | None:
        if not 0 <= state < self.n_states:
            raise SoptaError(f"{_NAME}: state {state} is outside 0..{self.n_states - 1}")
        n, sx, sy, sxx, syy, sc, ss = self.moments[state]
        if n == 0:
            return None
        mx, my = sx / n, sy / n
        variance = max(0.0, sxx / n - mx * mx) + max(0.0, syy / n - my * my)
        resultant = min(1.0, float(np.hypot(sc, ss) / n))
        heading_std = float(np.sqrt(-2.0 * np.log(resultant))) if resultant > 0 else float(np.pi)
        return StatePoses(
            state=int(state),
            count=int(n),
            mean_position=np.array([mx, my]),
            position_std=float(np.sqrt(variance)),
            mean_heading=float(np.arctan2(ss, sc)),
            heading_std=heading_std,
        )

    def _check(self, state: int, option: int) -> None:
        if not 0 <= state < self.n_states:
            raise SoptaError(f"{_NAME}: state {state} is outside 0..{self.n_states - 1}")
        if not 0 <= option < self.n_options:
            raise SoptaError(f"{_NAME}: option {option} is outside 0..{self.n_options - 1}")

    # -- persistence -------------------------------------------------------------------------
    _ARRAYS = (
        "count",
        "steps",
        "reward",
        "position",
        "goal_count",
        "goal_steps",
        "goal_reward",
        "cut",
        "moments",
    )

    def save(self, path: str | Path) -> None:
        save_state(
            path,
            kind="causal_map",
            name=_NAME,
            arrays={name: getattr(self, name) for name in self._ARRAYS},
            meta={"n_states": self.n_states, "n_options": self.n_options},
        )

    @classmethod
    def load(cls, path: str | Path) -> TransitionCounts:
        arrays, meta = load_state(path, kind="causal_map", name=_NAME)
        n_states, n_options = _sizes(meta, path)
        loaded = cls(n_states, n_options)
        expected = {name: getattr(loaded, name) for name in cls._ARRAYS}
        for name, array in arrays_like(path, arrays, expected, who=_NAME).items():
            if array.dtype.kind == "i" and array.size and array.min() < 0:
                raise SoptaError(f"{path}: {name!r} holds negative values")
            setattr(loaded, name, array)
        return loaded


def _sizes(meta: dict[str, Any], path: str | Path) -> tuple[int, int]:
    try:
        n_states, n_options = meta["n_states"], meta["n_options"]
    except (KeyError, TypeError):
        raise SoptaError(f"{path}: {_NAME} metadata lacks n_states/n_options") from None
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (n_states, n_options)):
        raise SoptaError(f"{path}: {_NAME} n_states/n_options must be integers")
    if n_states < 1 or n_options < 1 or n_states * n_options * n_states > _MAX_CELLS:
        raise SoptaError(f"{path}: {_NAME} n_states={n_states}, n_options={n_options} out of range")
    return n_states, n_options
