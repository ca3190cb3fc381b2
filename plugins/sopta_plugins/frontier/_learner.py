"""A frontier-return explorer over the learner's own model of its options (Go-Explore style).

Go-Explore (Ecoffet et al., Nature 2021) "returns to the frontier of what it has seen before it
explores". Here, in an exploring episode:

    target = the reached state left least often by an option      ties broken at random
    go:      o = argmax h(s, .) over the options s offers,  h = model.reach_values(target)
             (the discounted probability of reaching the target, planned over the counts)
             until the robot is in the target, no known option leads there (h = 0), or
             ``return_decisions`` decisions went by
    explore: o = the option tried least often in s among those it offers, ties at random

Each episode explores with probability ``max(explore_min, explore * explore_decay^n)``; the
others are epsilon-greedy on the task's values. The task's values Q are learned from every
option, exploring or not, by prioritized sweeping over the model and ``episode_sweeps`` full
sweeps at the end of every episode (the same SMDP backups as ``option_sweep``), so a goal
found while exploring is backed up at once. ``greedy`` is greedy on Q.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sopta import (
    FloatArray,
    Learner,
    OptionModel,
    SoptaError,
    State,
    load_state,
    save_state,
    state_int,
)

__all__ = ["Frontier"]

_NAME = "frontier"
_SEED_TAG = 0xF207
_EXPLOIT, _GO, _EXPLORE = 0, 1, 2


class Frontier(Learner):
    """Plan to the least-tried state over the counts, then explore from there."""

    needs_features = False

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        *,
        seed: int = 0,
        gamma: float = 1.0,
        explore: float = 1.0,
        explore_decay: float = 0.99,
        explore_min: float = 0.0,
        epsilon: float = 0.05,
        return_decisions: int = 50,
        budget: int = 10,
        threshold: float = 1e-4,
        episode_sweeps: int = 100,
        initial_q: float = 0.0,
        accelerate: bool = True,
        config: dict[str, Any] | None = None,
    ) -> None:
        self.model = OptionModel(n_states, n_actions, gamma, accelerate=accelerate)
        self.n_states, self.n_actions = int(n_states), int(n_actions)
        self.gamma = float(gamma)
        self.explore0, self.explore_decay, self.explore_min = explore, explore_decay, explore_min
        self.epsilon = float(epsilon)
        self.return_decisions = int(return_decisions)
        self.budget, self.threshold, self.episode_sweeps = budget, threshold, episode_sweeps
        self._config = dict(config or {})
        self.q: FloatArray = np.full((self.n_states, self.n_actions), float(initial_q))
        self._rng = np.random.default_rng([int(seed), _SEED_TAG])
        self._every = np.ones(self.n_actions, dtype=bool)
        self.episodes = 0
        self._last: tuple[int, int] | None = None
        self.phase = _EXPLOIT
        self.target = -1
        self._decisions = 0
        self._reach: FloatArray | None = None
        #: exploring episodes so far, and those whose robot reached its target
        self.frontier_episodes = 0
        self.targets_reached = 0

    @property
    def explore_probability(self) -> float:
        return max(self.explore_min, self.explore0 * self.explore_decay**self.episodes)

    # -- the frontier ------------------------------------------------------------------------
    def choose_target(self) -> int:
        """The reached state left least often by an option (ties at random); -1 if none."""
        reached = self.model.reached
        if not reached.any():
            return -1
        visits = np.where(reached, self.model.visits, np.iinfo(np.int64).max)
        least = np.flatnonzero(visits == visits.min())
        return int(least[0] if len(least) == 1 else self._rng.choice(least))

    def _least_tried(self, s: int, offered: np.ndarray) -> int:
        tries = np.where(offered, self.model.tries[s], np.iinfo(np.int64).max)
        least = np.flatnonzero(tries == tries.min())
        return int(least[0] if len(least) == 1 else self._rng.choice(least))

    def _random_best(self, values: np.ndarray) -> int:
        best = np.flatnonzero(values == values.max())
        return int(best[0] if len(best) == 1 else self._rng.choice(best))

    def _decide(self, s: int, offered: np.ndarray) -> int:
        if self.phase == _GO:
            if s == self.target:
                self.targets_reached += 1
                self.phase = _EXPLORE
            elif self._decisions >= self.return_decisions:
                self.phase = _EXPLORE
            else:
                assert self._reach is not None
                values = np.where(offered, self._reach[s], -np.inf)
                if values.max() <= 0.0:  # no known way to the target from here
                    self.phase = _EXPLORE
                else:
                    self._decisions += 1
                    return self._random_best(values)
        if self.phase == _EXPLORE:
            return self._least_tried(s, offered)
        if self._rng.random() < self.epsilon:
            return int(self._rng.choice(np.flatnonzero(offered)))
        return self._random_best(np.where(offered, self.q[s], -np.inf))

    # -- the Learner interface ---------------------------------------------------------------
    def _check(self, state: State) -> tuple[int, np.ndarray]:
        s = int(state.winner)
        if not 0 <= s < self.n_states:
            raise SoptaError(f"{_NAME}: state {s} is outside the table of {self.n_states} states")
        if state.available is None:
            return s, self._every
        mask = np.asarray(state.available, dtype=bool)
        if mask.shape != (self.n_actions,) or not mask.any():
            raise SoptaError(
                f"{_NAME}: State.available must be a boolean mask of {self.n_actions} options "
                f"with at least one True, got {state.available!r}"
            )
        return s, mask

    def _learn(self, reward: float, duration: int, next_state: int | None) -> None:
        if self._last is None:
            raise SoptaError(f"{_NAME}: step() or end_episode() before begin_episode()")
        s, o = self._last
        self.model.record(s, o, float(reward), int(duration), next_state)
        self.model.sweep(self.q, s, o, budget=self.budget, threshold=self.threshold)

    def begin_episode(self, state: State) -> int:
        s, offered = self._check(state)
        self.phase, self._decisions, self._reach = _EXPLOIT, 0, None
        if self._rng.random() < self.explore_probability:
            self.frontier_episodes += 1
            self.target = self.choose_target()
            if self.target < 0:
                self.phase = _EXPLORE
            else:
                goal = np.zeros(self.n_states, dtype=bool)
                goal[self.target] = True
                self._reach = self.model.reach_values(goal)
                self.phase = _GO
        self._last = (s, self._decide(s, offered))
        return self._last[1]

    def step(self, reward: float, duration: int, state: State) -> int:
        s, offered = self._check(state)
        self._learn(reward, duration, s)
        self._last = (s, self._decide(s, offered))
        return self._last[1]

    def end_episode(self, reward: float, duration: int, state: State, *, terminated: bool) -> None:
        self._check(state)
        self._learn(reward, duration, None)  # the goal, or the step cap: no bootstrap
        if self.episode_sweeps:
            self.model.value_iteration(self.q, max_sweeps=self.episode_sweeps)
        self._last = None
        self.phase = _EXPLOIT
        self.episodes += 1

    def greedy(self, state: State) -> int:
        s, offered = self._check(state)
        return int(np.argmax(np.where(offered, self.q[s], -np.inf)))

    # -- persistence -------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        save_state(
            path,
            kind="learner",
            name=_NAME,
            arrays={
                "q": self.q,
                "reach": self._reach if self._reach is not None else np.zeros((0, 0)),
                **self.model.arrays(),
            },
            meta={
                "config": self._config,
                "episodes": self.episodes,
                "rng_state": self._rng.bit_generator.state,
                "last": list(self._last) if self._last is not None else None,
                "phase": self.phase,
                "target": self.target,
                "decisions": self._decisions,
                "frontier_episodes": self.frontier_episodes,
                "targets_reached": self.targets_reached,
            },
        )

    def load(self, path: str | Path) -> None:
        arrays, meta = load_state(path, kind="learner", name=_NAME)
        shape = (self.n_states, self.n_actions)
        q = arrays.get("q")
        if q is None or q.shape != shape or not np.all(np.isfinite(q)):
            raise SoptaError(f"{path}: no finite 'q' table of shape {shape}")
        reach = arrays.get("reach")
        if reach is None or reach.shape not in ((0, 0), shape):
            raise SoptaError(f"{path}: no 'reach' table of shape {shape} (or empty)")
        self.model.restore(arrays, str(path))
        counters = {
            key: state_int(meta, key, path, minimum=minimum)
            for key, minimum in (
                ("episodes", 0),
                ("phase", 0),
                ("target", -1),
                ("decisions", 0),
                ("frontier_episodes", 0),
                ("targets_reached", 0),
            )
        }
        if counters["phase"] > _EXPLORE or counters["target"] >= self.n_states:
            raise SoptaError(f"{path}: corrupted frontier phase or target")
        last = meta.get("last")
        if last is not None and not (
            isinstance(last, list)
            and len(last) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in last)
            and 0 <= last[0] < self.n_states
            and 0 <= last[1] < self.n_actions
        ):
            raise SoptaError(f"{path}: field 'last' is not a (state, option) of the table")
        rng = np.random.default_rng()
        try:
            rng.bit_generator.state = meta["rng_state"]
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise SoptaError(
                f"{path}: field 'rng_state' is not a generator state ({exc})"
            ) from None
        self.q = q.astype(np.float64, copy=True)
        self._reach = reach.astype(np.float64, copy=True) if reach.size else None
        self._rng = rng
        self.episodes = counters["episodes"]
        self.phase = counters["phase"]
        self.target = counters["target"]
        self._decisions = counters["decisions"]
        self.frontier_episodes = counters["frontier_episodes"]
        self.targets_reached = counters["targets_reached"]
        self._last = (int(last[0]), int(last[1])) if last is not None else None
