"""What the robot remembers of arriving at its states: where its odometry was, what it saw.

The causal map keeps the counts of ``(state, option) -> next state``; it places a state by the
simulator's pose (a diagnostic). To navigate to a goal given as the robot can know it -- a
scan taken there, or a position in its own odometry frame -- the planner needs the robot's own
record of each arrival: the odometry reading (``World.odometry``: dead reckoning from the
episode's start) and the view (the sensation) where each option ended. An
:class:`ArrivalMemory` keeps, per execution,

    (state s, option o) -> (state s' where it ended, or GOAL where the task's reward ended the
                            episode; primitive steps; odometry at the end)

with the episode's start as an arrival too (odometry (0, 0, 0)), and, per state, a uniform
sample (reservoir sampling, Vitter 1985) of the sensations seen on arriving there. Nothing in
it is the simulator's pose.
"""

from __future__ import annotations

from array import array
from pathlib import Path

import numpy as np

from .._base.errors import SoptaError
from .._base.state_io import load_state, save_state, state_int
from .interfaces import FloatArray, IntArray

__all__ = ["ArrivalMemory"]

_KIND = "arrival_memory"
_NAME = "arrivals"


class ArrivalMemory:
    """Arrivals at states, in the robot's own terms.

    Node ``n_states`` is GOAL: where an execution ended the episode at the task's goal (the
    world's reward said so); :attr:`START` marks an episode's first state (no option led there).

    Args:
        n_states: the learner's states (winners or places).
        n_options: options.
        scans_per_state: how many sensations each node keeps (a uniform sample of its
            arrivals).
        seed: the reservoir's own generator (it draws from no stream of the run).
    """

    #: ``option`` of an episode's first arrival
    START = -1

    def __init__(
        self, n_states: int, n_options: int, *, scans_per_state: int = 16, seed: int = 0
    ) -> None:
        if n_states < 1 or n_options < 1 or scans_per_state < 1:
            raise SoptaError(
                f"ArrivalMemory: n_states, n_options and scans_per_state must be >= 1, got "
                f"{n_states}, {n_options}, {scans_per_state}"
            )
        self.n_states = int(n_states)
        self.n_options = int(n_options)
        self.scans_per_state = int(scans_per_state)
        self._rng = np.random.default_rng([int(seed), 0xA771])
        self._state = array("q")  # where the option started (-1 for an episode's start)
        self._option = array("q")
        self._end = array("q")  # the node it ended in (n_states: GOAL)
        self._steps = array("q")
        self._odometry = array("d")  # x, y, theta per arrival
        self._seen = np.zeros(self.n_states + 1, dtype=np.int64)
        self._scans: np.ndarray | None = None  # (nodes, scans_per_state, dim) float32
        # the odometry where each kept scan was seen (nodes, scans_per_state, 3)
        self._scan_odometry = np.zeros((self.n_states + 1, self.scans_per_state, 3))
        self._episodes = 0

    @property
    def goal_node(self) -> int:
        """The node of the task's goal (where the world's reward ended an episode)."""
        return self.n_states

    # -- recording ---------------------------------------------------------------------------
    def start(self, state: int, odometry: FloatArray, observation: FloatArray) -> None:
        """An episode begins in ``state`` (odometry (0, 0, 0) by its definition)."""
        self._episodes += 1
        self._add(-1, self.START, state, 0, odometry, observation)

    def arrive(
        self,
        state: int,
        option: int,
        end: int,
        steps: int,
        odometry: FloatArray,
        observation: FloatArray,
        *,
        at_goal: bool = False,
    ) -> None:
        """``option`` from ``state`` ended in ``end`` after ``steps`` primitive steps, with
        the odometry reading ``odometry`` and the sensation ``observation`` there;
        ``at_goal``: it ended the episode at the task's goal (its node is GOAL)."""
        self._add(state, option, self.goal_node if at_goal else end, steps, odometry, observation)

    def _add(
        self,
        state: int,
        option: int,
        end: int,
        steps: int,
        odometry: FloatArray,
        observation: FloatArray,
    ) -> None:
        if not 0 <= end <= self.n_states:
            raise SoptaError(f"ArrivalMemory: state {end} is outside 0..{self.n_states - 1}")
        self._state.append(int(state))
        self._option.append(int(option))
        self._end.append(int(end))
        self._steps.append(int(steps))
        self._odometry.extend(float(v) for v in odometry[:3])
        self._keep(end, observation, odometry)

    def _keep(self, node: int, observation: FloatArray, odometry: FloatArray) -> None:
        """Reservoir sampling: after n arrivals at ``node`` each is kept with probability
        ``scans_per_state / n``."""
        if self._scans is None:
            self._scans = np.zeros(
                (self.n_states + 1, self.scans_per_state, len(observation)), dtype=np.float32
            )
        seen = int(self._seen[node])
        self._seen[node] += 1
        slot = seen if seen < self.scans_per_state else int(self._rng.integers(seen + 1))
        if slot < self.scans_per_state:
            self._scans[node, slot] = observation
            self._scan_odometry[node, slot] = odometry[:3]

    # -- queries -----------------------------------------------------------------------------
    @property
    def arrivals(self) -> int:
        return len(self._end)

    def table(self) -> tuple[IntArray, IntArray, IntArray, IntArray, FloatArray]:
        """Every arrival: (state it came from or -1, option or START, node, steps, odometry
        (n, 3))."""
        return (
            np.array(self._state, dtype=np.int64),
            np.array(self._option, dtype=np.int64),
            np.array(self._end, dtype=np.int64),
            np.array(self._steps, dtype=np.int64),
            np.array(self._odometry, dtype=np.float64).reshape(-1, 3),
        )

    def scans(self, node: int) -> FloatArray:
        """The sensations kept for ``node`` (``(k, dim)``, k <= scans_per_state)."""
        if self._scans is None:
            return np.zeros((0, 0))
        kept = min(int(self._seen[node]), self.scans_per_state)
        return np.asarray(self._scans[node, :kept], dtype=np.float64)

    def scan_odometry(self, node: int) -> FloatArray:
        """The odometry where each of :meth:`scans` was seen, ``(k, 3)``."""
        kept = min(int(self._seen[node]), self.scans_per_state)
        return np.array(self._scan_odometry[node, :kept])

    def positions(self, node: int) -> FloatArray:
        """The odometry (x, y) of every arrival at ``node``, ``(k, 2)``."""
        _, _, end, _, odometry = self.table()
        return odometry[end == node, :2]

    # -- persistence -------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        state, option, end, steps, odometry = self.table()
        scans = self._scans if self._scans is not None else np.zeros((self.n_states + 1, 0, 0))
        save_state(
            path,
            kind=_KIND,
            name=_NAME,
            arrays={
                "state": state,
                "option": option,
                "end": end,
                "steps": steps,
                "odometry": odometry,
                "seen": self._seen,
                "scans": scans.astype(np.float32),
                "scan_odometry": self._scan_odometry,
            },
            meta={
                "n_states": self.n_states,
                "n_options": self.n_options,
                "scans_per_state": self.scans_per_state,
                "episodes": self._episodes,
            },
        )

    @classmethod
    def load(cls, path: str | Path) -> ArrivalMemory:
        """Read a file written by :meth:`save`; a foreign or inconsistent one raises
        SoptaError naming the file and what is wrong."""
        arrays, meta = load_state(path, kind=_KIND, name=_NAME)
        n_states = state_int(meta, "n_states", path, minimum=1)
        n_options = state_int(meta, "n_options", path, minimum=1)
        per_state = state_int(meta, "scans_per_state", path, minimum=1)
        memory = cls(n_states, n_options, scans_per_state=per_state)
        memory._episodes = state_int(meta, "episodes", path)
        needed = ("state", "option", "end", "steps", "odometry", "seen", "scans", "scan_odometry")
        missing = [key for key in needed if key not in arrays]
        if missing:
            raise SoptaError(f"{path}: arrival memory lacks {', '.join(missing)}")
        n = len(arrays["end"])
        for key in ("state", "option", "steps"):
            if arrays[key].shape != (n,):
                raise SoptaError(f"{path}: {key} has shape {arrays[key].shape}, expected ({n},)")
        if arrays["odometry"].shape != (n, 3):
            raise SoptaError(f"{path}: odometry has shape {arrays['odometry'].shape}")
        end = arrays["end"].astype(np.int64)
        if n and (end.min() < 0 or end.max() > n_states):
            raise SoptaError(f"{path}: an arrival's node lies outside 0..{n_states}")
        seen = arrays["seen"].astype(np.int64)
        if seen.shape != (n_states + 1,) or np.any(seen < 0):
            raise SoptaError(f"{path}: seen has shape {seen.shape}, expected ({n_states + 1},)")
        scans = arrays["scans"]
        if (
            scans.ndim != 3
            or scans.shape[0] != n_states + 1
            or scans.shape[1] not in (0, per_state)
        ):
            raise SoptaError(f"{path}: scans has shape {scans.shape}")
        memory._state = array("q", arrays["state"].astype(np.int64).tolist())
        memory._option = array("q", arrays["option"].astype(np.int64).tolist())
        memory._end = array("q", end.tolist())
        memory._steps = array("q", arrays["steps"].astype(np.int64).tolist())
        memory._odometry = array("d", arrays["odometry"].astype(np.float64).ravel().tolist())
        if arrays["scan_odometry"].shape != (n_states + 1, per_state, 3):
            raise SoptaError(f"{path}: scan_odometry has shape {arrays['scan_odometry'].shape}")
        memory._scan_odometry = arrays["scan_odometry"].astype(np.float64)
        memory._seen = seen
        memory._scans = scans.astype(np.float32) if scans.shape[1] else None
        return memory
