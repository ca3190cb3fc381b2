"""A learner's own model of its options: counts of (state, option) -> next state, with the mean
discounted return and discount of each, and the SMDP backups over it.

The references (issue 24): R-max (Brafman and Tennenholtz 2002) and MBIE-EB (Strehl and
Littman 2008) count how often each (state, option) pair was tried; Dyna (Sutton 1990) and
prioritized sweeping (Moore and Atkeson 1993) back a found reward up through a learned model
"at once instead of over many episodes". An option of ``k`` primitive steps that earned the
discounted reward ``R`` and ended in ``s'`` is recorded as

    n(s, o) += 1        R_sum(s, o) += R        G(s, o, s') += gamma^k

so that the SMDP backup of the certainty-equivalent model (Sutton, Precup & Singh 1999) is

    Q(s, o) = R_sum(s, o) / n(s, o) + sum_s' G(s, o, s') / n(s, o) * max_o' Q(s', o')

(``G / n`` is the probability of reaching ``s'`` times the mean ``gamma^k`` of getting
there); an execution that ended the episode (the goal, or the step cap) adds to ``n`` and
``R_sum`` and nothing to ``G``: no bootstrap after it. A pair never tried keeps the value the
caller gave it (R-max's optimism lives there).

It sees only integer states and option indices and the (R, k, s') the runtime gives every
learner, so it works over any state model: the winner, or a place model's places. Learner
plugins share it through the public API (``sopta.OptionModel``) instead of importing each
other.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._base.errors import SoptaError
from .interfaces import FloatArray, IntArray

__all__ = ["OptionModel"]

#: the largest table one model may hold (states x options x states)
_MAX_CELLS = 50_000_000


class OptionModel:
    """Counts and sums over ``n_states x n_options (x n_states)``; the backups over them.

    Args:
        n_states: the learner's number of states.
        n_options: the number of options.
        gamma: discount per primitive step (``gamma^k`` discounts an option of ``k`` steps).
    """

    def __init__(
        self, n_states: int, n_options: int, gamma: float, *, accelerate: bool = True
    ) -> None:
        if n_states < 1 or n_options < 1:
            raise SoptaError(
                f"OptionModel needs at least one state and one option, got {n_states} and "
                f"{n_options}"
            )
        if n_states * n_options * n_states > _MAX_CELLS:
            raise SoptaError(f"OptionModel: {n_states} states x {n_options} options is too large")
        if not 0.0 <= gamma <= 1.0:
            raise SoptaError(f"OptionModel: gamma must lie in [0, 1], got {gamma}")
        self.n_states = int(n_states)
        self.n_options = int(n_options)
        self.gamma = float(gamma)
        #: prioritized sweeping by the compiled kernel (True) or the numpy reference (False);
        #: both give the same values (to rounding: tests/test_exploration.py)
        self.accelerate = bool(accelerate)
        #: executions of each pair, episode ends included
        self.tries: IntArray = np.zeros((self.n_states, self.n_options), dtype=np.int64)
        #: sum of the discounted returns R of each pair's executions
        self.return_sum: FloatArray = np.zeros((self.n_states, self.n_options))
        #: sum of gamma^k over the executions of (s, o) that ended in s'
        self.discount_sum: FloatArray = np.zeros((self.n_states, self.n_options, self.n_states))
        #: executions of (s, o) that ended in s' (the counts the backups do not need, kept for
        #: the frontier: which states were reached at all)
        self.next_count: IntArray = np.zeros(
            (self.n_states, self.n_options, self.n_states), dtype=np.int64
        )

    # -- recording ---------------------------------------------------------------------------
    def record(
        self, state: int, option: int, reward: float, duration: int, next_state: int | None
    ) -> None:
        """Option ``option`` ran from ``state`` for ``duration`` steps and earned the discounted
        ``reward``; it ended in ``next_state`` (None: the episode ended with it)."""
        if not (0 <= state < self.n_states and 0 <= option < self.n_options):
            raise SoptaError(
                f"OptionModel: (state {state}, option {option}) is outside the table of "
                f"{self.n_states} states x {self.n_options} options"
            )
        if duration < 1:
            raise SoptaError(f"OptionModel: an option must last at least one step, got {duration}")
        if not np.isfinite(reward):
            raise SoptaError(f"OptionModel: the reward {reward!r} is not finite")
        self.tries[state, option] += 1
        self.return_sum[state, option] += float(reward)
        if next_state is not None:
            if not 0 <= next_state < self.n_states:
                raise SoptaError(
                    f"OptionModel: next state {next_state} is outside 0..{self.n_states - 1}"
                )
            self.discount_sum[state, option, next_state] += self.gamma**duration
            self.next_count[state, option, next_state] += 1

    @property
    def visits(self) -> IntArray:
        """How often each state was left by an option (the sum of its pairs' tries)."""
        return self.tries.sum(axis=1)

    @property
    def reached(self) -> np.ndarray:
        """The states the robot was in at a decision: left by an option or reached by one."""
        return (self.visits > 0) | (self.next_count.sum(axis=(0, 1)) > 0)

    # -- backups -----------------------------------------------------------------------------
    def targets(self, q: FloatArray, bonus: FloatArray | None = None) -> FloatArray:
        """The SMDP backup of every pair under ``q`` (with ``bonus`` added to the mean return,
        if given); pairs never tried keep their value in ``q``."""
        self._check_table(q)
        tried = self.tries > 0
        n = np.maximum(self.tries, 1)
        value = q.max(axis=1)
        target = (self.return_sum + self.discount_sum @ value) / n
        if bonus is not None:
            target = target + bonus
        return np.where(tried, target, q)

    def value_iteration(
        self,
        q: FloatArray,
        *,
        bonus: FloatArray | None = None,
        tolerance: float = 1e-6,
        max_sweeps: int = 10_000,
    ) -> int:
        """Full sweeps of :meth:`targets` into ``q`` (in place) until no value moves by more
        than ``tolerance``; returns the sweeps taken (``max_sweeps`` if it did not settle:
        with ``gamma = 1`` and a loop that never ends an episode it need not)."""
        for sweep in range(1, max_sweeps + 1):
            new = self.targets(q, bonus)
            change = float(np.max(np.abs(new - q))) if q.size else 0.0
            q[...] = new
            if change <= tolerance:
                return sweep
        return max_sweeps

    def sweep(
        self,
        q: FloatArray,
        state: int,
        option: int,
        *,
        bonus: FloatArray | None = None,
        budget: int = 50,
        threshold: float = 1e-4,
    ) -> int:
        """Prioritized sweeping (Moore and Atkeson 1993) into ``q``, in place, starting from the
        pair ``(state, option)`` just tried: the pair of largest |target - value| is backed up,
        then every pair that led to its state gets the priority of its own change, until
        ``budget`` backups or no priority above ``threshold``. Returns the backups done.

        The priorities are one array over all pairs (a few hundred for the tables a
        distinctive-state model makes), so taking the largest is one vector argmax instead of
        a heap. The compiled kernel (``accelerate``) visits only the predecessors' rows; the
        numpy reference recomputes every target per backup, as one vector operation."""
        self._check_table(q)
        if self.accelerate:
            has_bonus = bonus is not None
            return int(
                _sweep_kernel(
                    q,
                    self.tries,
                    self.return_sum,
                    self.discount_sum,
                    bonus if bonus is not None else _NO_BONUS,
                    has_bonus,
                    int(state),
                    int(option),
                    int(budget),
                    float(threshold),
                )
            )
        priority = np.zeros(q.shape)
        target = self.targets(q, bonus)
        priority[state, option] = abs(target[state, option] - q[state, option])
        n = np.maximum(self.tries, 1)
        backups = 0
        while backups < budget:
            flat = int(np.argmax(priority))
            s, o = divmod(flat, self.n_options)
            if priority[s, o] <= threshold:
                break
            priority[s, o] = 0.0
            q[s, o] = self._target_of(q, s, o, n, bonus)
            backups += 1
            # the pairs that lead into s: their targets moved with V(s)
            lead = self.discount_sum[:, :, s] > 0
            if not lead.any():
                continue
            value = q.max(axis=1)
            pred_target = (self.return_sum + self.discount_sum @ value) / n
            if bonus is not None:
                pred_target = pred_target + bonus
            change = np.where(lead, np.abs(pred_target - q), 0.0)
            priority = np.maximum(priority, change)
        return backups

    def _target_of(
        self, q: FloatArray, s: int, o: int, n: IntArray, bonus: FloatArray | None
    ) -> float:
        if self.tries[s, o] == 0:
            return float(q[s, o])
        value = q.max(axis=1)
        target = (self.return_sum[s, o] + self.discount_sum[s, o] @ value) / n[s, o]
        return float(target + (bonus[s, o] if bonus is not None else 0.0))

    def reach_values(
        self, goal: IntArray | np.ndarray, *, tolerance: float = 1e-6, max_sweeps: int = 1000
    ) -> FloatArray:
        """``h(s, o)``: the discounted probability, in the model, of reaching a state of
        ``goal`` (a boolean mask over states) by taking ``o`` in ``s`` and then the best
        options: ``h = sum_s' G/n (1 if goal[s'] else max_o' h(s', o'))``. Untried pairs are 0
        (no known way on); value iteration from 0 until no value moves by ``tolerance``."""
        goal = np.asarray(goal, dtype=bool)
        if goal.shape != (self.n_states,):
            raise SoptaError(
                f"OptionModel.reach_values: goal must be a mask of {self.n_states} states"
            )
        n = np.maximum(self.tries, 1)
        p = self.discount_sum / n[:, :, None]
        h = np.zeros((self.n_states, self.n_options))
        for _ in range(max_sweeps):
            value = np.where(goal, 1.0, h.max(axis=1))
            new = p @ value
            if float(np.max(np.abs(new - h))) <= tolerance:
                return new
            h = new
        return h

    # -- state -------------------------------------------------------------------------------
    def arrays(self) -> dict[str, np.ndarray]:
        """The model as named arrays (for a learner's ``save``)."""
        return {
            "model_tries": self.tries,
            "model_return_sum": self.return_sum,
            "model_discount_sum": self.discount_sum,
            "model_next_count": self.next_count,
        }

    def restore(self, arrays: dict[str, np.ndarray], where: str) -> None:
        """Read what :meth:`arrays` gave back in (a learner's ``load``); ``where`` names the
        file in errors."""
        pairs = (self.n_states, self.n_options)
        triples = (*pairs, self.n_states)
        expected = {
            "model_tries": (pairs, np.int64),
            "model_return_sum": (pairs, np.float64),
            "model_discount_sum": (triples, np.float64),
            "model_next_count": (triples, np.int64),
        }
        for key, (shape, dtype) in expected.items():
            array = arrays.get(key)
            if array is None or array.shape != shape or array.dtype != dtype:
                raise SoptaError(f"{where}: no {key!r} array of shape {shape} ({np.dtype(dtype)})")
            if dtype == np.float64 and not np.all(np.isfinite(array)):
                raise SoptaError(f"{where}: {key!r} holds non-finite values")
            if dtype == np.int64 and np.any(array < 0):
                raise SoptaError(f"{where}: {key!r} holds negative counts")
        self.tries = arrays["model_tries"].copy()
        self.return_sum = arrays["model_return_sum"].copy()
        self.discount_sum = arrays["model_discount_sum"].copy()
        self.next_count = arrays["model_next_count"].copy()

    def _check_table(self, q: FloatArray) -> None:
        if q.shape != (self.n_states, self.n_options):
            raise SoptaError(
                f"OptionModel: a value table must have shape ({self.n_states}, "
                f"{self.n_options}), got {q.shape}"
            )


_NO_BONUS = np.zeros((1, 1))


@njit(cache=True)
def _target(q, tries, return_sum, discount_sum, bonus, has_bonus, value, s, o):  # type: ignore[no-untyped-def]
    """The SMDP backup of one pair under ``value`` (an untried pair keeps its value)."""
    if tries[s, o] == 0:
        return q[s, o]
    total = return_sum[s, o]
    for s2 in range(value.shape[0]):
        total += discount_sum[s, o, s2] * value[s2]
    total /= tries[s, o]
    if has_bonus:
        total += bonus[s, o]
    return total


@njit(cache=True)
def _sweep_kernel(q, tries, return_sum, discount_sum, bonus, has_bonus, s0, o0, budget, threshold):  # type: ignore[no-untyped-def]
    """``OptionModel.sweep``, compiled: the same priorities, order and backups."""
    n_states, n_options = q.shape
    value = np.empty(n_states)
    for s in range(n_states):
        value[s] = q[s].max()
    priority = np.zeros((n_states, n_options))
    priority[s0, o0] = abs(
        _target(q, tries, return_sum, discount_sum, bonus, has_bonus, value, s0, o0) - q[s0, o0]
    )
    backups = 0
    while backups < budget:
        best, bs, bo = -1.0, 0, 0
        for s in range(n_states):
            for o in range(n_options):
                if priority[s, o] > best:
                    best, bs, bo = priority[s, o], s, o
        if best <= threshold:
            break
        priority[bs, bo] = 0.0
        q[bs, bo] = _target(q, tries, return_sum, discount_sum, bonus, has_bonus, value, bs, bo)
        value[bs] = q[bs].max()
        backups += 1
        for sp in range(n_states):
            for op in range(n_options):
                if discount_sum[sp, op, bs] > 0.0:
                    change = abs(
                        _target(q, tries, return_sum, discount_sum, bonus, has_bonus, value, sp, op)
                        - q[sp, op]
                    )
                    if change > priority[sp, op]:
                        priority[sp, op] = change
    return backups
