"""MBIE-EB's exploration bonus on the reward of an inner learner.

Per decision (s, o) -> (R, k, s') of the inner learner:

    n(s, o) += 1
    R'      = R + beta / sqrt(n(s, o))        the reward the inner learner learns from

so the first tries of a pair are worth ``beta`` more than their reward and the bonus fades as
the pair is tried (Strehl and Littman 2008, "MBIE-EB"; here over (state, option), with the
counts the learner keeps itself from the decisions it makes: it sees only integer states and
option indices, so any state model works). The inner learner chooses every option and learns
every value: ``greedy`` is its greedy policy, whose values carry what the bonuses added while
they lasted.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from sopta import IntArray, Learner, SoptaError, State, load_state, save_state

__all__ = ["CountBonus"]

_NAME = "count_bonus"
_INNER = "inner__"  # prefix of the inner learner's arrays in this learner's file


class CountBonus(Learner):
    """``beta / sqrt(n(s, o))`` added to the reward the inner learner sees.

    Args:
        inner: the learner underneath (chooses the options, learns the values).
        n_states, n_actions: the table of counts.
        beta: the bonus scale (0: the inner learner unchanged).
        inner_name: the inner learner's registered name (its state file's name).
    """

    def __init__(
        self, inner: Learner, n_states: int, n_actions: int, *, beta: float, inner_name: str
    ) -> None:
        if beta < 0 or not np.isfinite(beta):
            raise SoptaError(f"count_bonus: beta must be a finite number >= 0, got {beta}")
        self.inner = inner
        self.inner_name = inner_name
        self.beta = float(beta)
        self.gamma = inner.gamma
        self.needs_features = bool(getattr(inner, "needs_features", True))
        self.counts: IntArray = np.zeros((int(n_states), int(n_actions)), dtype=np.int64)
        self._last: tuple[int, int] | None = None  # the (state, option) being executed

    def bonus(self, state: int, option: int) -> float:
        """The bonus of the execution of (state, option) that just ended (counted)."""
        return self.beta / float(np.sqrt(self.counts[state, option])) if self.beta else 0.0

    def _check(self, state: State) -> int:
        s = int(state.winner)
        if not 0 <= s < self.counts.shape[0]:
            raise SoptaError(
                f"count_bonus: state {s} is outside the table of {self.counts.shape[0]} states"
            )
        return s

    def _shaped(self, reward: float) -> float:
        if self._last is None:
            raise SoptaError("count_bonus: step() or end_episode() before begin_episode()")
        s, o = self._last
        self.counts[s, o] += 1
        return float(reward) + self.bonus(s, o)

    def begin_episode(self, state: State) -> int:
        s = self._check(state)
        option = int(self.inner.begin_episode(state))
        self._last = (s, option)
        return option

    def step(self, reward: float, duration: int, state: State) -> int:
        s = self._check(state)
        option = int(self.inner.step(self._shaped(reward), duration, state))
        self._last = (s, option)
        return option

    def end_episode(self, reward: float, duration: int, state: State, *, terminated: bool) -> None:
        self._check(state)
        self.inner.end_episode(self._shaped(reward), duration, state, terminated=terminated)
        self._last = None

    def greedy(self, state: State) -> int:
        return int(self.inner.greedy(state))

    # -- persistence -------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """The counts and the inner learner's own state file, embedded (one safe file)."""
        with tempfile.TemporaryDirectory() as scratch:
            inner_path = Path(scratch) / "inner.npz"
            self.inner.save(inner_path)
            arrays, meta = load_state(inner_path, kind="learner", name=self.inner_name)
        save_state(
            path,
            kind="learner",
            name=_NAME,
            arrays={"counts": self.counts, **{_INNER + k: v for k, v in arrays.items()}},
            meta={
                "inner_name": self.inner_name,
                "inner_meta": meta,
                "beta": self.beta,
                "last": list(self._last) if self._last is not None else None,
            },
        )

    def load(self, path: str | Path) -> None:
        arrays, meta = load_state(path, kind="learner", name=_NAME)
        counts = arrays.get("counts")
        if counts is None or counts.shape != self.counts.shape or counts.dtype != np.int64:
            raise SoptaError(f"{path}: no counts of shape {self.counts.shape}")
        if np.any(counts < 0):
            raise SoptaError(f"{path}: negative counts")
        if meta.get("inner_name") != self.inner_name:
            raise SoptaError(
                f"{path}: saved over the learner {meta.get('inner_name')!r}, not "
                f"{self.inner_name!r}"
            )
        last = meta.get("last")
        if last is not None and not (
            isinstance(last, list)
            and len(last) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in last)
            and 0 <= last[0] < self.counts.shape[0]
            and 0 <= last[1] < self.counts.shape[1]
        ):
            raise SoptaError(f"{path}: field 'last' is not a (state, option) of the table")
        inner_meta = meta.get("inner_meta")
        if not isinstance(inner_meta, dict):
            raise SoptaError(f"{path}: field 'inner_meta' must be an object")
        inner_arrays = {k[len(_INNER) :]: v for k, v in arrays.items() if k.startswith(_INNER)}
        with tempfile.TemporaryDirectory() as scratch:
            inner_path = Path(scratch) / "inner.npz"
            save_state(
                inner_path,
                kind="learner",
                name=self.inner_name,
                arrays=inner_arrays,
                meta=inner_meta,
            )
            self.inner.load(inner_path)
        self.counts = counts.copy()
        self._last = (int(last[0]), int(last[1])) if last is not None else None
