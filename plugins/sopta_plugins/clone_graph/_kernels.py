"""The passes of a clone-structured HMM over recorded episodes: E-step, Viterbi, filtering.

George et al. (2021): every view ``v`` has ``n_clones`` hidden states ``v * n_clones + k``
(``k = 0 .. n_clones - 1``) that emit only ``v``, so the emission matrix is a fixed 0/1 matrix and
every message lives on the clones of the view seen at that time: a vector of ``n_clones``
numbers, and a transition between two distinctive states is the ``n_clones x n_clones`` block
``T[a, clones(v), clones(v')]`` of the action-conditioned transition tensor ``T[a, i, j] = P(z' = j
| z = i, a)``. A pass over an episode is a product of such blocks, which is why training is cheap
(O(steps x n_clones^2) per pass instead of O(steps x hidden states^2)).

Episodes are given flat (:class:`Sequences`): the views of all episodes one after another, the
action taken from each view (-1 after an episode's last view) and the episode offsets.

Two interchangeable backends, which agree to rounding:

* numba kernels (``e_step``, ``viterbi_counts``), one compiled loop over all episodes;
* numpy references (``e_step_numpy``, ``viterbi_counts_numpy``), a Python loop over the time
  steps and array operations over the clones: the plain statement of the recursions below.

Scaled forward-backward (Rabiner 1989), with ``B_t = T[a_t, clones(v_t), clones(v_t+1)]``::

    alpha_0 = pi[clones(v_0)] / c_0                 c_0 = sum pi[clones(v_0)]
    alpha_t = (alpha_t-1 @ B_t-1) / c_t             c_t = sum (alpha_t-1 @ B_t-1)
    beta_end = 1,   beta_t = (B_t @ beta_t+1) / d_t
    log P(v_1.. | v_0, a) + log P(v_0) = sum_t log c_t
    xi_t(i, j) ∝ alpha_t(i) B_t(i, j) beta_t+1(j)   (normalised to sum 1: the expected count of
                                                    clone i -> clone j under action a_t)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from sopta import FloatArray, IntArray, SoptaError

__all__ = [
    "Sequences",
    "e_step",
    "e_step_numpy",
    "viterbi_counts",
    "viterbi_counts_numpy",
]


@dataclass(frozen=True)
class Sequences:
    """Episodes of <view, action, view> triples, flat.

    Attributes:
        views: every episode's views one after another, shape (N,).
        actions: the action taken from each view; -1 after an episode's last view, shape (N,).
        starts: offsets of the episodes in ``views``, shape (E + 1,), ``starts[-1] == N``.
    """

    views: IntArray
    actions: IntArray
    starts: IntArray

    @classmethod
    def from_episodes(
        cls, episodes: list[tuple[IntArray, IntArray]], n_views: int, n_actions: int
    ) -> Sequences:
        """Check and join ``(views (n + 1,), actions (n,))`` pairs; a bad episode raises
        SoptaError naming it."""
        views, actions, starts = [], [], [0]
        for index, (ep_views, ep_actions) in enumerate(episodes):
            v = np.asarray(ep_views)
            a = np.asarray(ep_actions)
            where = f"clone_graph: episode {index}"
            if v.ndim != 1 or a.ndim != 1 or len(v) != len(a) + 1:
                raise SoptaError(
                    f"{where}: needs n + 1 views for n options, got shapes {v.shape} and {a.shape}"
                )
            if v.dtype.kind not in "iu" or (len(a) and a.dtype.kind not in "iu"):
                raise SoptaError(f"{where}: views and options must be integers")
            if v.min() < 0 or v.max() >= n_views:
                raise SoptaError(f"{where}: a view lies outside 0 .. {n_views - 1}")
            if len(a) and (a.min() < 0 or a.max() >= n_actions):
                raise SoptaError(f"{where}: an option lies outside 0 .. {n_actions - 1}")
            views.append(v.astype(np.int64))
            actions.append(np.append(a.astype(np.int64), -1))
            starts.append(starts[-1] + len(v))
        if not views:
            return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(1, np.int64))
        return cls(np.concatenate(views), np.concatenate(actions), np.asarray(starts, np.int64))

    @property
    def n_episodes(self) -> int:
        return len(self.starts) - 1

    @property
    def n_transitions(self) -> int:
        """Number of <view, action, view> triples (option executions)."""
        return int(np.count_nonzero(self.actions >= 0))


# -- E-step (Baum-Welch) -----------------------------------------------------------------------
@njit(cache=True)
def _e_step(
    T: FloatArray,
    pi: FloatArray,
    views: IntArray,
    actions: IntArray,
    starts: IntArray,
    n_clones: int,
    counts: FloatArray,
    pi_counts: FloatArray,
) -> float:
    C = n_clones
    n = views.shape[0]
    alpha = np.empty((n, C))
    beta = np.empty((n, C))
    loglik = 0.0
    for e in range(starts.shape[0] - 1):
        t0 = starts[e]
        t1 = starts[e + 1]
        base = views[t0] * C
        total = 0.0
        for k in range(C):
            alpha[t0, k] = pi[base + k]
            total += alpha[t0, k]
        if total <= 0.0:
            return -np.inf
        for k in range(C):
            alpha[t0, k] /= total
        loglik += np.log(total)
        for t in range(t0 + 1, t1):
            a = actions[t - 1]
            i0 = views[t - 1] * C
            j0 = views[t] * C
            total = 0.0
            for j in range(C):
                acc = 0.0
                for i in range(C):
                    acc += alpha[t - 1, i] * T[a, i0 + i, j0 + j]
                alpha[t, j] = acc
                total += acc
            if total <= 0.0:
                return -np.inf
            for j in range(C):
                alpha[t, j] /= total
            loglik += np.log(total)
        for k in range(C):
            beta[t1 - 1, k] = 1.0
        for t in range(t1 - 2, t0 - 1, -1):
            a = actions[t]
            i0 = views[t] * C
            j0 = views[t + 1] * C
            total = 0.0
            for i in range(C):
                acc = 0.0
                for j in range(C):
                    acc += T[a, i0 + i, j0 + j] * beta[t + 1, j]
                beta[t, i] = acc
                total += acc
            for i in range(C):
                beta[t, i] /= total
        total = 0.0
        for k in range(C):
            total += alpha[t0, k] * beta[t0, k]
        for k in range(C):
            pi_counts[base + k] += alpha[t0, k] * beta[t0, k] / total
        xi = np.empty((C, C))
        for t in range(t0, t1 - 1):
            a = actions[t]
            i0 = views[t] * C
            j0 = views[t + 1] * C
            total = 0.0
            for i in range(C):
                for j in range(C):
                    xi[i, j] = alpha[t, i] * T[a, i0 + i, j0 + j] * beta[t + 1, j]
                    total += xi[i, j]
            for i in range(C):
                for j in range(C):
                    counts[a, i0 + i, j0 + j] += xi[i, j] / total
    return loglik


def e_step(
    T: FloatArray, pi: FloatArray, seqs: Sequences, n_clones: int
) -> tuple[FloatArray, FloatArray, float]:
    """Expected transition counts (A, H, H), expected initial counts (H,) and the data's
    log-likelihood under (T, pi), compiled. A sequence impossible under T gives -inf."""
    counts = np.zeros_like(T)
    pi_counts = np.zeros_like(pi)
    loglik = _e_step(T, pi, seqs.views, seqs.actions, seqs.starts, n_clones, counts, pi_counts)
    return counts, pi_counts, float(loglik)


def e_step_numpy(
    T: FloatArray, pi: FloatArray, seqs: Sequences, n_clones: int
) -> tuple[FloatArray, FloatArray, float]:
    """The numpy reference of :func:`e_step`: a loop over time steps, vectors over clones."""
    C = n_clones
    counts = np.zeros_like(T)
    pi_counts = np.zeros_like(pi)
    loglik = 0.0
    clones = np.arange(C)
    for e in range(seqs.n_episodes):
        views = seqs.views[seqs.starts[e] : seqs.starts[e + 1]]
        actions = seqs.actions[seqs.starts[e] : seqs.starts[e + 1] - 1]
        blocks = [
            T[a, v * C + clones[:, None], w * C + clones[None, :]]
            for a, v, w in zip(actions, views[:-1], views[1:], strict=True)
        ]
        alpha = np.empty((len(views), C))
        beta = np.empty((len(views), C))
        message = pi[views[0] * C + clones]
        for t in range(len(views)):
            if t > 0:
                message = alpha[t - 1] @ blocks[t - 1]
            total = message.sum()
            if total <= 0.0:
                return counts, pi_counts, -np.inf
            alpha[t] = message / total
            loglik += np.log(total)
        beta[-1] = 1.0
        for t in range(len(views) - 2, -1, -1):
            message = blocks[t] @ beta[t + 1]
            beta[t] = message / message.sum()
        gamma0 = alpha[0] * beta[0]
        pi_counts[views[0] * C + clones] += gamma0 / gamma0.sum()
        for t, (a, v, w) in enumerate(zip(actions, views[:-1], views[1:], strict=True)):
            xi = alpha[t][:, None] * blocks[t] * beta[t + 1][None, :]
            counts[a, v * C + clones[:, None], w * C + clones[None, :]] += xi / xi.sum()
    return counts, pi_counts, float(loglik)


# -- Viterbi (hard EM) -------------------------------------------------------------------------
@njit(cache=True)
def _viterbi(
    log_T: FloatArray,
    log_pi: FloatArray,
    views: IntArray,
    actions: IntArray,
    starts: IntArray,
    n_clones: int,
    counts: FloatArray,
    pi_counts: FloatArray,
    path: IntArray,
) -> float:
    C = n_clones
    n = views.shape[0]
    delta = np.empty((n, C))
    back = np.zeros((n, C), dtype=np.int64)
    joint = 0.0
    for e in range(starts.shape[0] - 1):
        t0 = starts[e]
        t1 = starts[e + 1]
        base = views[t0] * C
        for k in range(C):
            delta[t0, k] = log_pi[base + k]
        for t in range(t0 + 1, t1):
            a = actions[t - 1]
            i0 = views[t - 1] * C
            j0 = views[t] * C
            for j in range(C):
                best = -np.inf
                arg = 0
                for i in range(C):
                    score = delta[t - 1, i] + log_T[a, i0 + i, j0 + j]
                    if score > best:
                        best = score
                        arg = i
                delta[t, j] = best
                back[t, j] = arg
        best = -np.inf
        arg = 0
        for k in range(C):
            if delta[t1 - 1, k] > best:
                best = delta[t1 - 1, k]
                arg = k
        if best == -np.inf:
            return -np.inf
        joint += best
        path[t1 - 1] = views[t1 - 1] * C + arg
        for t in range(t1 - 1, t0, -1):
            arg = back[t, arg]
            path[t - 1] = views[t - 1] * C + arg
        pi_counts[path[t0]] += 1.0
        for t in range(t0, t1 - 1):
            counts[actions[t], path[t], path[t + 1]] += 1.0
    return joint


def _logs(T: FloatArray, pi: FloatArray) -> tuple[FloatArray, FloatArray]:
    with np.errstate(divide="ignore"):
        return np.log(T), np.log(pi)


def viterbi_counts(
    T: FloatArray, pi: FloatArray, seqs: Sequences, n_clones: int
) -> tuple[FloatArray, FloatArray, float, IntArray]:
    """Transition counts (A, H, H) and initial counts (H,) along each episode's most probable
    clone path, the joint log-probability of the paths and the data, and the paths (N,),
    compiled. Ties go to the lowest clone index."""
    counts = np.zeros_like(T)
    pi_counts = np.zeros_like(pi)
    path = np.zeros(len(seqs.views), dtype=np.int64)
    log_T, log_pi = _logs(T, pi)
    joint = _viterbi(
        log_T, log_pi, seqs.views, seqs.actions, seqs.starts, n_clones, counts, pi_counts, path
    )
    return counts, pi_counts, float(joint), path


def viterbi_counts_numpy(
    T: FloatArray, pi: FloatArray, seqs: Sequences, n_clones: int
) -> tuple[FloatArray, FloatArray, float, IntArray]:
    """The numpy reference of :func:`viterbi_counts` (max-product forward, then backtrace)."""
    C = n_clones
    counts = np.zeros_like(T)
    pi_counts = np.zeros_like(pi)
    path = np.zeros(len(seqs.views), dtype=np.int64)
    log_T, log_pi = _logs(T, pi)
    joint = 0.0
    clones = np.arange(C)
    for e in range(seqs.n_episodes):
        t0, t1 = int(seqs.starts[e]), int(seqs.starts[e + 1])
        views = seqs.views[t0:t1]
        actions = seqs.actions[t0 : t1 - 1]
        delta = log_pi[views[0] * C + clones]
        back = np.zeros((len(views), C), dtype=np.int64)
        for t in range(1, len(views)):
            block = log_T[actions[t - 1], views[t - 1] * C + clones[:, None], views[t] * C + clones]
            scores = delta[:, None] + block
            back[t] = np.argmax(scores, axis=0)
            delta = scores[back[t], clones]
        arg = int(np.argmax(delta))
        if delta[arg] == -np.inf:
            return counts, pi_counts, -np.inf, path
        joint += float(delta[arg])
        clone = np.empty(len(views), dtype=np.int64)
        clone[-1] = arg
        for t in range(len(views) - 1, 0, -1):
            clone[t - 1] = back[t, clone[t]]
        path[t0:t1] = views * C + clone
        pi_counts[path[t0]] += 1.0
        np.add.at(counts, (actions, path[t0 : t1 - 1], path[t0 + 1 : t1]), 1.0)
    return counts, pi_counts, float(joint), path
