"""A clone-structured cognitive graph: places that explain the causal level's triples.

George, Rikhye, Gothoskar, Guntupalli, Dedieu and Lázaro-Gredilla, "Clone-structured graph
representations enable flexible learning and vicarious evaluation of cognitive maps" (Nature
Communications 12:2392, 2021): "an action-conditioned hidden Markov model" in which "each
observation is mapped to a set of hidden states ('clones')" that emit only that observation, so
that "the same observation in different contexts" is explained by different clones. Training by
EM (Baum-Welch, with a pseudocount), then by Viterbi (hard EM), splits an aliased observation by
its sequence context; inference is filtering on the learned graph.

Here the observations are sopta's views (the winner of the feature learner at a distinctive
state), the actions are the options, and a clone is a place: the hidden state the filtered
belief puts most weight on. Kuipers' Spatial Semantic Hierarchy makes the same move "by
abduction": a place is what explains the <view, action, view> triples of the causal level.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from sopta import (
    FloatArray,
    IntArray,
    PlaceModel,
    SoptaError,
    arrays_like,
    load_state,
    save_state,
    state_int,
)

from ._kernels import Sequences, e_step, e_step_numpy, viterbi_counts, viterbi_counts_numpy

__all__ = ["CloneGraph", "EpisodeLike"]

_NAME = "clone_graph"
_KIND = "place_model"
#: the largest transition tensor a config or a file may ask for (options x hidden states^2)
_MAX_CELLS = 20_000_000


class EpisodeLike(Protocol):
    """What :meth:`CloneGraph.fit` reads of an episode (``sopta.ViewEpisode`` has it)."""

    @property
    def views(self) -> IntArray: ...

    @property
    def options(self) -> IntArray: ...


class CloneGraph(PlaceModel):
    """An action-conditioned HMM with ``n_clones`` hidden clones per view.

    Hidden state ``z = v * n_clones + k`` is clone ``k`` of view ``v`` and emits only ``v``.
    The model is ``pi[z]`` (the first distinctive state of an episode) and ``T[o, z, z'] = P(z'
    | z, option o)``, each the normalised expected counts plus ``pseudocount``::

        T[o, z, :] = (N[o, z, :] + pseudocount) / sum_z' (N[o, z, z'] + pseudocount)

    which is the MAP estimate under a symmetric Dirichlet prior, so that a transition never seen
    keeps a small probability (a held-out view is never impossible).

    Args:
        n_views: number of views (the feature learner's units).
        n_options: number of options.
        n_clones: hidden clones per view, >= 1 (1 gives a first-order model of the views).
        pseudocount: added to every count, >= 0.
        em_iterations: most Baum-Welch iterations.
        viterbi_iterations: most hard-EM iterations after EM (0: none).
        tolerance: stop a phase when an iteration improves its objective by less than this,
            per option execution (nats).
        accelerate: numba kernels (True) or the numpy references (False); they agree to
            rounding.
    """

    def __init__(
        self,
        n_views: int,
        n_options: int,
        n_clones: int = 10,
        pseudocount: float = 1e-3,
        em_iterations: int = 100,
        viterbi_iterations: int = 20,
        tolerance: float = 1e-4,
        accelerate: bool = True,
    ) -> None:
        if n_views < 1 or n_options < 1 or n_clones < 1:
            raise SoptaError(
                f"{_NAME}: needs at least one view, option and clone, got {n_views}, "
                f"{n_options} and {n_clones}"
            )
        hidden = n_views * n_clones
        if n_options * hidden * hidden > _MAX_CELLS:
            raise SoptaError(
                f"{_NAME}: {n_views} views x {n_clones} clones x {n_options} options is a "
                f"transition table of {n_options * hidden * hidden} cells, more than {_MAX_CELLS}"
            )
        if not (math.isfinite(pseudocount) and pseudocount >= 0):
            raise SoptaError(f"{_NAME}: pseudocount must be finite and >= 0, got {pseudocount}")
        if em_iterations < 0 or viterbi_iterations < 0:
            raise SoptaError(f"{_NAME}: iterations must be >= 0")
        self.n_views = int(n_views)
        self.n_options = int(n_options)
        self.n_clones = int(n_clones)
        self.pseudocount = float(pseudocount)
        self.em_iterations = int(em_iterations)
        self.viterbi_iterations = int(viterbi_iterations)
        self.tolerance = float(tolerance)
        self.accelerate = bool(accelerate)
        # before fit: every clone of a view as likely as every other (a first-order model)
        self.T: FloatArray = np.full((self.n_options, hidden, hidden), 1.0 / hidden)
        self.pi: FloatArray = np.full(hidden, 1.0 / hidden)
        self._view: int = -1
        self._belief: FloatArray = np.zeros(self.n_clones)

    @property
    def n_hidden(self) -> int:
        """Hidden states: ``n_views * n_clones``."""
        return self.n_views * self.n_clones

    @property
    def n_places(self) -> int:
        """Every clone is a place: ``n_views * n_clones`` (those no episode needed stay
        unvisited)."""
        return self.n_hidden

    # -- training ------------------------------------------------------------------------------
    def sequences(self, episodes: Sequence[EpisodeLike]) -> Sequences:
        """The episodes' views and options, checked and joined."""
        return Sequences.from_episodes(
            [(ep.views, ep.options) for ep in episodes], self.n_views, self.n_options
        )

    def fit(self, episodes: Sequence[EpisodeLike], rng: np.random.Generator) -> dict[str, Any]:
        """EM from a random start (``rng``), then Viterbi training; returns a JSON-able report.

        The report's ``em_objective`` and ``viterbi_objective`` are what each phase maximises,
        per option execution: the log-likelihood plus the pseudocount's log prior
        ``pseudocount * sum log T`` (EM: the data's likelihood; Viterbi: the joint of the data
        and its most probable clone path); neither decreases from one iteration to the next.
        """
        seqs = self.sequences(episodes)
        executions = seqs.n_transitions
        report: dict[str, Any] = {
            "model": _NAME,
            "episodes": seqs.n_episodes,
            "executions": executions,
            "n_clones": self.n_clones,
        }
        if seqs.n_episodes == 0:
            return report
        per = 1.0 / max(executions, 1)
        # a random start breaks the symmetry between the clones of a view (George et al.)
        self._set_model(rng.random(self.T.shape), np.ones(self.n_hidden))
        em_step = e_step if self.accelerate else e_step_numpy
        objective: list[float] = []
        for _ in range(self.em_iterations):
            counts, pi_counts, loglik = em_step(self.T, self.pi, seqs, self.n_clones)
            objective.append((loglik + self.log_prior()) * per)
            if len(objective) > 1 and objective[-1] - objective[-2] < self.tolerance:
                break
            self._set_model(counts, pi_counts)
        report["em_iterations"] = len(objective)
        report["em_objective"] = objective
        hard_step = viterbi_counts if self.accelerate else viterbi_counts_numpy
        hard: list[float] = []
        for _ in range(self.viterbi_iterations):
            counts, pi_counts, joint, _ = hard_step(self.T, self.pi, seqs, self.n_clones)
            hard.append((joint + self.log_prior()) * per)
            if len(hard) > 1 and hard[-1] - hard[-2] < self.tolerance:
                break
            self._set_model(counts, pi_counts)
        report["viterbi_iterations"] = len(hard)
        report["viterbi_objective"] = hard
        report["log_likelihood_per_execution"] = self.log_likelihood(seqs) * per
        report["clones_used"] = int(np.unique(self.decode(seqs)).size)
        return report

    def _set_model(self, counts: FloatArray, pi_counts: FloatArray) -> None:
        """The M-step: counts plus the pseudocount, normalised (a row with no mass: uniform)."""
        self.T = _normalise(counts + self.pseudocount)
        self.pi = _normalise(pi_counts + self.pseudocount)

    def log_prior(self) -> float:
        """``pseudocount * (sum log T + sum log pi)``: the Dirichlet prior's part of the
        objective that the M-step maximises (0 without a pseudocount)."""
        if self.pseudocount == 0.0:
            return 0.0
        return self.pseudocount * float(np.log(self.T).sum() + np.log(self.pi).sum())

    def log_likelihood(self, seqs: Sequences) -> float:
        """``log P(all views | options)`` under the model (forward pass; -inf if impossible)."""
        step = e_step if self.accelerate else e_step_numpy
        return step(self.T, self.pi, seqs, self.n_clones)[2]

    def decode(self, seqs: Sequences) -> IntArray:
        """The most probable clone of every view of ``seqs`` (Viterbi, per episode)."""
        step = viterbi_counts if self.accelerate else viterbi_counts_numpy
        return step(self.T, self.pi, seqs, self.n_clones)[3]

    # -- filtering -----------------------------------------------------------------------------
    def reset(self, view: int, observation: FloatArray | None = None) -> int:
        """A new episode whose first distinctive state shows ``view``: the belief is ``pi`` on
        the view's clones; returns the most probable clone. The sensation is not used: the
        clones tell places apart by their history alone."""
        view = self._check_view(view)
        self._view = view
        self._belief = _normalise(self.pi[self._clones(view)].copy())
        return self.place()

    def step(self, option: int, view: int, observation: FloatArray | None = None) -> int:
        """Option ``option`` ended where ``view`` is seen: one step of forward filtering,
        ``b'(z') ∝ sum_z b(z) T[option, z, z']`` on the clones of ``view``; returns the most
        probable clone. Should ``view`` be impossible from the belief (only without a
        pseudocount), the belief restarts as in :meth:`reset`."""
        self._check_started()
        option = self._check_option(option)
        view = self._check_view(view)
        block = self.T[option][self._clones(self._view)][:, self._clones(view)]
        message = self._belief @ block
        total = message.sum()
        self._view = view
        if total > 0.0:
            self._belief = message / total
        else:
            self._belief = _normalise(self.pi[self._clones(view)].copy())
        return self.place()

    def place(self) -> int:
        """The most probable clone now (lowest index on ties)."""
        self._check_started()
        return self._view * self.n_clones + int(np.argmax(self._belief))

    def belief(self) -> FloatArray:
        """The filtered belief over all hidden states (zero outside the current view's clones)."""
        self._check_started()
        full = np.zeros(self.n_hidden)
        full[self._clones(self._view)] = self._belief
        return full

    def predict_views(self, option: int) -> FloatArray:
        """``P(next view | history, option)`` from the filtered belief, shape (n_views,)."""
        self._check_started()
        option = self._check_option(option)
        hidden = self._belief @ self.T[option][self._clones(self._view)]
        return hidden.reshape(self.n_views, self.n_clones).sum(axis=1)

    def _clones(self, view: int) -> slice:
        return slice(view * self.n_clones, (view + 1) * self.n_clones)

    def _check_started(self) -> None:
        if self._view < 0:
            raise SoptaError(f"{_NAME}: reset() must start an episode first")

    def _check_view(self, view: int) -> int:
        if not 0 <= int(view) < self.n_views:
            raise SoptaError(f"{_NAME}: view {view} outside 0 .. {self.n_views - 1}")
        return int(view)

    def _check_option(self, option: int) -> int:
        if not 0 <= int(option) < self.n_options:
            raise SoptaError(f"{_NAME}: option {option} outside 0 .. {self.n_options - 1}")
        return int(option)

    # -- persistence ---------------------------------------------------------------------------
    def config(self) -> dict[str, Any]:
        return {
            "n_views": self.n_views,
            "n_options": self.n_options,
            "n_clones": self.n_clones,
            "pseudocount": self.pseudocount,
            "em_iterations": self.em_iterations,
            "viterbi_iterations": self.viterbi_iterations,
            "tolerance": self.tolerance,
            "accelerate": self.accelerate,
        }

    def save(self, path: str | Path) -> None:
        """``T`` and ``pi`` with the config, through ``sopta.save_state`` (npz, no pickle). The
        filtering belief is not saved: a loaded model starts with :meth:`reset`."""
        save_state(
            path, kind=_KIND, name=_NAME, arrays={"T": self.T, "pi": self.pi}, meta=self.config()
        )

    @classmethod
    def load(cls, path: str | Path) -> CloneGraph:
        """Read a model written by :meth:`save`; a foreign, corrupted or inconsistent file
        raises SoptaError naming the file and what is wrong."""
        # no file may hold more than the largest model a config may ask for
        arrays, meta = load_state(path, kind=_KIND, name=_NAME, max_bytes=8 * _MAX_CELLS + 2**20)
        n_views = state_int(meta, "n_views", path, minimum=1)
        n_options = state_int(meta, "n_options", path, minimum=1)
        n_clones = state_int(meta, "n_clones", path, minimum=1)
        hidden = n_views * n_clones
        if n_options * hidden * hidden > _MAX_CELLS:
            raise SoptaError(f"{path}: {_NAME} sizes out of range")
        try:
            model = cls(
                n_views,
                n_options,
                n_clones,
                pseudocount=float(meta["pseudocount"]),
                em_iterations=state_int(meta, "em_iterations", path),
                viterbi_iterations=state_int(meta, "viterbi_iterations", path),
                tolerance=float(meta["tolerance"]),
                accelerate=bool(meta["accelerate"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise SoptaError(f"{path}: {_NAME} metadata is incomplete or invalid ({exc})") from None
        expected = {"T": model.T, "pi": model.pi}
        for name, array in arrays_like(path, arrays, expected, who=_NAME).items():
            if array.min() < 0 or not np.allclose(array.sum(axis=-1), 1.0):
                raise SoptaError(f"{path}: {name!r} is not a table of probabilities")
            setattr(model, name, array)
        return model


def _normalise(table: FloatArray) -> FloatArray:
    """Rows (the last axis) scaled to sum 1; a row without mass becomes uniform."""
    sums = table.sum(axis=-1, keepdims=True)
    width = table.shape[-1]
    return np.where(sums > 0, table / np.where(sums > 0, sums, 1.0), 1.0 / width)
