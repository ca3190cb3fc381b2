"""Prioritized sweeping over the learner's own model of its options (Moore and Atkeson 1993;
Dyna, Sutton 1990), with MBIE-EB's bonus and R-max's optimism as options.

Per decision (s, o) -> (R, k, s'):

    model.record(s, o, R, k, s')                     counts, sum R, sum gamma^k per s'
    sweep Q   from (s, o)                            the task's values: R / n + G / n . V
    sweep Q+  from (s, o), with beta / sqrt(n(s, o)) the values the agent explores by
    o'  = epsilon-greedy(Q+(s', .)) over the options s' offers      ties broken at random

and at the end of an episode ``episode_sweeps`` full sweeps of both tables (Dyna's planning
over every pair). A pair never tried is worth ``initial_q`` in Q and ``untried_value`` in Q+
(R-max: an untried pair is as good as that). A found reward is backed up through the model at
once: along a chain the agent walked once, every state before it learns the reward in the
same episode (tests/test_exploration.py). ``greedy`` is greedy on Q, the task's values.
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

__all__ = ["OptionSweep"]

_NAME = "option_sweep"
_SEED_TAG = 0x5EE9


class OptionSweep(Learner):
    """Model-based SMDP values from prioritized sweeps; epsilon-greedy on the bonus values."""

    needs_features = False

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        *,
        seed: int = 0,
        gamma: float = 1.0,
        epsilon: float = 0.05,
        epsilon_decay: float = 1.0,
        epsilon_min: float = 0.0,
        beta: float = 0.0,
        untried_value: float = 0.0,
        initial_q: float = 0.0,
        budget: int = 10,
        threshold: float = 1e-4,
        episode_sweeps: int = 100,
        accelerate: bool = True,
        config: dict[str, Any] | None = None,
    ) -> None:
        self.model = OptionModel(n_states, n_actions, gamma, accelerate=accelerate)
        self.n_states, self.n_actions = int(n_states), int(n_actions)
        self.gamma = float(gamma)
        self.epsilon0, self.epsilon_decay, self.epsilon_min = epsilon, epsilon_decay, epsilon_min
        self.beta, self.untried_value, self.initial_q = beta, untried_value, initial_q
        self.budget, self.threshold, self.episode_sweeps = budget, threshold, episode_sweeps
        self._config = dict(config or {})
        self.q: FloatArray = np.full((self.n_states, self.n_actions), float(initial_q))
        self.q_explore: FloatArray = np.full((self.n_states, self.n_actions), float(untried_value))
        self._rng = np.random.default_rng([int(seed), _SEED_TAG])
        self._every = np.ones(self.n_actions, dtype=bool)
        self.episodes = 0
        self._last: tuple[int, int] | None = None

    @property
    def epsilon(self) -> float:
        return max(self.epsilon_min, self.epsilon0 * self.epsilon_decay**self.episodes)

    def bonus(self) -> FloatArray:
        """``beta / sqrt(n(s, o))`` of every tried pair (0 where untried: the backups keep
        those at ``untried_value``)."""
        tries = self.model.tries
        return np.where(tries > 0, self.beta / np.sqrt(np.maximum(tries, 1)), 0.0)

    # -- decisions ---------------------------------------------------------------------------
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

    def _choose(self, s: int, offered: np.ndarray) -> int:
        if self._rng.random() < self.epsilon:
            return int(self._rng.choice(np.flatnonzero(offered)))
        values = np.where(offered, self.q_explore[s], -np.inf)
        best = np.flatnonzero(values == values.max())
        return int(best[0] if len(best) == 1 else self._rng.choice(best))

    def _learn(self, reward: float, duration: int, next_state: int | None) -> None:
        if self._last is None:
            raise SoptaError(f"{_NAME}: step() or end_episode() before begin_episode()")
        s, o = self._last
        self.model.record(s, o, float(reward), int(duration), next_state)
        self.model.sweep(self.q, s, o, budget=self.budget, threshold=self.threshold)
        self.model.sweep(
            self.q_explore, s, o, bonus=self.bonus(), budget=self.budget, threshold=self.threshold
        )

    def begin_episode(self, state: State) -> int:
        s, offered = self._check(state)
        self._last = (s, self._choose(s, offered))
        return self._last[1]

    def step(self, reward: float, duration: int, state: State) -> int:
        s, offered = self._check(state)
        self._learn(reward, duration, s)
        self._last = (s, self._choose(s, offered))
        return self._last[1]

    def end_episode(self, reward: float, duration: int, state: State, *, terminated: bool) -> None:
        self._check(state)
        self._learn(reward, duration, None)  # the goal, or the step cap: no bootstrap
        if self.episode_sweeps:
            self.model.value_iteration(self.q, max_sweeps=self.episode_sweeps)
            self.model.value_iteration(
                self.q_explore, bonus=self.bonus(), max_sweeps=self.episode_sweeps
            )
        self._last = None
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
            arrays={"q": self.q, "q_explore": self.q_explore, **self.model.arrays()},
            meta={
                "config": self._config,
                "episodes": self.episodes,
                "rng_state": self._rng.bit_generator.state,
                "last": list(self._last) if self._last is not None else None,
            },
        )

    def load(self, path: str | Path) -> None:
        arrays, meta = load_state(path, kind="learner", name=_NAME)
        shape = (self.n_states, self.n_actions)
        for key in ("q", "q_explore"):
            array = arrays.get(key)
            if array is None or array.shape != shape or not np.all(np.isfinite(array)):
                raise SoptaError(f"{path}: no finite {key!r} table of shape {shape}")
        self.model.restore(arrays, str(path))
        episodes = state_int(meta, "episodes", path)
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
        self.q = arrays["q"].astype(np.float64, copy=True)
        self.q_explore = arrays["q_explore"].astype(np.float64, copy=True)
        self._rng = rng
        self.episodes = episodes
        self._last = (int(last[0]), int(last[1])) if last is not None else None
