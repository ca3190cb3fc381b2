"""Tabular, episodic SARSA(lambda) over options as a semi-Markov decision process.

The state is the feature learner's winner ``State.winner``; an option of ``k`` primitive steps
earned the discounted reward ``R = sum_{i<k} gamma^i r_i`` (accumulated by the core). Per
decision (s, a) -> (R, k, s'):

    a'    = epsilon-greedy(Q(s', .)) over the options s' offers   ties broken at random
    delta = R + gamma^k Q(s', a') - Q(s, a)                  non-terminal decision
    delta = R - Q(s, a)                                      goal reached (and truncation, by
                                                             default: see bootstrap_on_truncation)
    e(s, a) = 1 (replacing) | e(s, a) + 1 (accumulating)
    Q     += alpha * delta * e
    e     *= gamma^k * lambda,   e = 0 where e < trace_cutoff

Traces are cleared at the start of every episode. Schedules are per episode:
``epsilon_n = max(epsilon_min, epsilon * epsilon_decay^n)`` and likewise for alpha, where ``n``
counts completed episodes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sopta import FloatArray, Learner, SoptaError, State, load_state, save_state, state_int

from ._kernels import DenseTraces, SparseTraces

__all__ = ["SarsaLambda"]

#: uniforms drawn from the generator at a time (two per decision)
_UNIFORM_BLOCK = 4096
#: mixed into the build seed so the learner's stream differs from other components' streams
_SEED_TAG = 0x5A45A


class SarsaLambda(Learner):
    """SMDP SARSA(lambda) with a Q table of ``n_states x n_actions``.

    Args:
        n_states: number of discrete states (the feature learner's ``max_units``).
        n_actions: number of options.
        seed: seeds the exploration stream (epsilon draws and tie-breaking).
        alpha, alpha_decay, alpha_min: step size and its per-episode schedule.
        gamma: discount per primitive step.
        lam: trace-decay parameter lambda.
        epsilon, epsilon_decay, epsilon_min: exploration rate and its per-episode schedule.
        accumulating: accumulating traces (``e += 1``) instead of replacing (``e = 1``).
        trace_cutoff: traces below this are set to zero.
        initial_q: initial value of every table entry.
        bootstrap_on_truncation: at a truncated episode end bootstrap on ``Q(s', a')`` as if
            the episode went on, instead of treating the cut like a terminal state.
        accelerate: numba sparse-trace backend (True) or the dense numpy reference (False);
            both give identical numbers.
    """

    #: the core passes only ``State.winner`` (features are not needed)
    needs_features = False

    def __init__(
        self,
        n_states: int,
        n_actions: int,
        *,
        seed: int = 0,
        alpha: float = 0.1,
        alpha_decay: float = 1.0,
        alpha_min: float = 0.0,
        gamma: float = 1.0,
        lam: float = 0.9,
        epsilon: float = 0.05,
        epsilon_decay: float = 1.0,
        epsilon_min: float = 0.0,
        accumulating: bool = False,
        trace_cutoff: float = 1e-8,
        initial_q: float = 0.0,
        bootstrap_on_truncation: bool = False,
        accelerate: bool = True,
        config: dict[str, Any] | None = None,
    ) -> None:
        if n_states < 1 or n_actions < 1:
            raise SoptaError(
                f"sarsa_lambda needs at least one state and one action, got {n_states} states "
                f"and {n_actions} actions"
            )
        self.n_states = int(n_states)
        self.n_actions = int(n_actions)
        self.alpha0 = float(alpha)
        self.alpha_decay = float(alpha_decay)
        self.alpha_min = float(alpha_min)
        self.gamma = float(gamma)
        self.lam = float(lam)
        self.epsilon0 = float(epsilon)
        self.epsilon_decay = float(epsilon_decay)
        self.epsilon_min = float(epsilon_min)
        self.accumulating = bool(accumulating)
        self.trace_cutoff = float(trace_cutoff)
        self.initial_q = float(initial_q)
        self.bootstrap_on_truncation = bool(bootstrap_on_truncation)
        self.accelerate = bool(accelerate)
        self._config = dict(config or {})

        self.q: FloatArray = np.full((self.n_states, self.n_actions), self.initial_q)
        self._every_option = np.ones(self.n_actions, dtype=bool)
        self._traces: SparseTraces | DenseTraces = (
            SparseTraces(self.q) if self.accelerate else DenseTraces(self.q)
        )
        self._rng = np.random.default_rng([int(seed), _SEED_TAG])
        self._uniforms = self._rng.random(_UNIFORM_BLOCK)
        self._upos = 0
        self.episodes = 0
        self._state = -1
        self._action = -1
        self._in_episode = False
        # per-episode schedule values and the decay of gamma^k lambda for the common k = 1
        self.alpha = self.alpha0
        self.epsilon = self.epsilon0
        self._apply_schedules()

    # -- schedules -------------------------------------------------------------------------
    def _apply_schedules(self) -> None:
        n = self.episodes
        self.alpha = max(self.alpha_min, self.alpha0 * self.alpha_decay**n)
        self.epsilon = max(self.epsilon_min, self.epsilon0 * self.epsilon_decay**n)

    def _discount(self, duration: int) -> float:
        if duration < 1:
            raise SoptaError(f"sarsa_lambda: an option must last at least one step, got {duration}")
        gamma = self.gamma
        return 1.0 if gamma == 1.0 else gamma**duration

    def _uniform_position(self) -> int:
        """Position of the next two uniforms, refilling the block from the generator."""
        position = self._upos
        if position + 2 > _UNIFORM_BLOCK:
            self._uniforms = self._rng.random(_UNIFORM_BLOCK)
            position = 0
        self._upos = position + 2
        return position

    def _offered(self, state: State) -> np.ndarray:
        """The options ``state`` offers (its ``available`` mask; every option by default)."""
        available = state.available
        if available is None:  # the common case, on every decision: no check, no copy
            return self._every_option
        mask = np.asarray(available, dtype=bool)
        if mask.shape != (self.n_actions,) or not mask.any():
            raise SoptaError(
                f"sarsa_lambda: State.available must be a boolean mask of {self.n_actions} "
                f"options with at least one True, got {available!r}"
            )
        return mask

    def _check_state(self, state: State) -> int:
        winner = state.winner
        if not 0 <= winner < self.n_states:
            raise SoptaError(
                f"sarsa_lambda: state {winner} is outside the Q table of {self.n_states} states "
                "(n_states comes from the feature learner's max_units)"
            )
        return int(winner)

    # -- the Learner interface -------------------------------------------------------------
    def begin_episode(self, state: State) -> int:
        s = self._check_state(state)
        self._traces.clear()
        self._apply_schedules()
        action = self._traces.select(
            s, self.epsilon, self._uniforms, self._uniform_position(), self._offered(state)
        )
        self._state, self._action = s, action
        self._in_episode = True
        return action

    def step(self, reward: float, duration: int, state: State) -> int:
        if not self._in_episode:
            raise SoptaError("sarsa_lambda: step() before begin_episode()")
        s_next = self._check_state(state)
        discount = self._discount(duration)
        action = self._traces.decide(
            self._state,
            self._action,
            float(reward),
            discount,
            s_next,
            self.alpha,
            discount * self.lam,
            self.trace_cutoff,
            self.accumulating,
            self.epsilon,
            self._uniforms,
            self._uniform_position(),
            self._offered(state),
        )
        self._state, self._action = s_next, action
        return action

    def end_episode(self, reward: float, duration: int, state: State, *, terminated: bool) -> None:
        if not self._in_episode:
            raise SoptaError("sarsa_lambda: end_episode() before begin_episode()")
        s_next = self._check_state(state)
        discount = self._discount(duration)
        if not terminated and self.bootstrap_on_truncation:
            # the cut is not part of the task: bootstrap on the on-policy next value
            self._traces.decide(
                self._state,
                self._action,
                float(reward),
                discount,
                s_next,
                self.alpha,
                discount * self.lam,
                self.trace_cutoff,
                self.accumulating,
                self.epsilon,
                self._uniforms,
                self._uniform_position(),
                self._offered(state),
            )
        else:
            delta = float(reward) - float(self.q[self._state, self._action])
            self._traces.final(
                self._state,
                self._action,
                delta,
                self.alpha,
                discount * self.lam,
                self.trace_cutoff,
                self.accumulating,
            )
        self._traces.clear()
        self._in_episode = False
        self._state = self._action = -1
        self.episodes += 1
        self._apply_schedules()

    def greedy(self, state: State) -> int:
        """The offered option of highest value (the lowest index on ties)."""
        row = self.q[self._check_state(state)]
        offered = self._offered(state)
        return int(np.argmax(np.where(offered, row, -np.inf)))

    def compiled(self) -> Any:
        """The compiled episode path's form (``sopta.compiled.CompiledLearner``), or
        ``NotCompiled`` with the reason (``_compiled``)."""
        from ._compiled import compiled_learner

        return compiled_learner(self)

    # -- introspection ---------------------------------------------------------------------
    @property
    def traces(self) -> FloatArray:
        """The eligibility traces as a table shaped like Q (a copy)."""
        return self._traces.dense()

    @property
    def n_active_traces(self) -> int:
        return self._traces.n_active

    # -- persistence -----------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write Q, the traces, the exploration stream and the counters (exact round trip)."""
        save_state(
            path,
            kind="learner",
            name="sarsa_lambda",
            arrays={"q": self.q, "traces": self._traces.dense(), "uniforms": self._uniforms},
            meta={
                "config": self._config,
                "n_states": self.n_states,
                "n_actions": self.n_actions,
                "episodes": self.episodes,
                "uniform_position": self._upos,
                "rng_state": self._rng.bit_generator.state,
                "state": self._state,
                "action": self._action,
                "in_episode": self._in_episode,
            },
        )

    def load(self, path: str | Path) -> None:
        """Restore what :meth:`save` wrote into this learner (same table shape required).

        The hyper-parameters stay this learner's own (so a saved table can be evaluated with
        another epsilon, say); the schedules continue from the saved episode count.
        """
        shape = (self.n_states, self.n_actions)
        # the sizes come from this learner's config, never from the file
        expected = 8 * (2 * self.n_states * self.n_actions + _UNIFORM_BLOCK) + 4096
        arrays, meta = load_state(path, kind="learner", name="sarsa_lambda", max_bytes=expected)
        q = _checked_array(arrays, "q", shape, path)
        traces = _checked_array(arrays, "traces", shape, path)
        uniforms = _checked_array(arrays, "uniforms", (_UNIFORM_BLOCK,), path)
        if np.any(traces < 0.0):
            raise SoptaError(f"{path}: negative eligibility traces")
        episodes = state_int(meta, "episodes", path)
        upos = state_int(meta, "uniform_position", path)
        s, a = (
            state_int(meta, "state", path, minimum=None),
            state_int(meta, "action", path, minimum=None),
        )
        in_episode = meta.get("in_episode")
        if not isinstance(in_episode, bool):
            raise SoptaError(f"{path}: field 'in_episode' must be true or false")
        rng = np.random.default_rng()
        try:
            rng.bit_generator.state = meta["rng_state"]
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise SoptaError(
                f"{path}: field 'rng_state' is not a generator state ({exc})"
            ) from None
        if episodes < 0 or not 0 <= upos <= _UNIFORM_BLOCK or upos % 2:
            raise SoptaError(f"{path}: corrupted sarsa_lambda counters")
        if in_episode and not (0 <= s < self.n_states and 0 <= a < self.n_actions):
            raise SoptaError(f"{path}: saved (state, action) ({s}, {a}) outside the table")
        self.q[...] = q  # in place: the backends hold views of self.q
        self._traces.set_dense(traces)
        self._uniforms = uniforms.copy()
        self._upos = upos
        self._rng = rng
        self.episodes = episodes
        self._state, self._action, self._in_episode = s, a, in_episode
        self._apply_schedules()


def _checked_array(
    arrays: dict[str, np.ndarray], key: str, shape: tuple[int, ...], path: str | Path
) -> FloatArray:
    if key not in arrays:
        raise SoptaError(f"{path}: sarsa_lambda state has no {key!r} array")
    array = arrays[key]
    if array.shape != shape or array.dtype != np.float64:
        raise SoptaError(
            f"{path}: {key!r} has shape {array.shape} and dtype {array.dtype}, expected "
            f"{shape} float64 (was it saved for another number of states or actions?)"
        )
    if not np.all(np.isfinite(array)):
        raise SoptaError(f"{path}: {key!r} holds non-finite values")
    return np.asarray(array, dtype=np.float64)
