"""Kept trajectories: every step of the episodes a config names (``evaluation.keep_trajectories``).

A run keeps, for each episode named there (``greedy``: its first greedy episode after
training; an integer: that training episode), one safe state file in its run directory,
``trajectory-greedy.npz`` or ``trajectory-episode-<k>.npz``, listed with its sha256 in the
run's result.json like every file of the run. It holds what the episode did, step by step:

- ``poses`` (n+1, 3): the robot's pose (x, y, theta) at the start and after every step (the
  simulator's pose: a picture's privilege, never something an agent reads);
- ``observations`` (n+1, size), float32: the sensation at each of those poses;
- ``rewards`` (n,): each step's reward;
- ``option_steps`` (d,): each decision's primitive steps, so ``option_of_step`` follows;
- ``winners`` (d+1,): the winner where each option started, then where the last ended;
- meta ``options``: the name of each decision's option, and ``label``.

``sopta replay`` animates these files and nothing else of the run.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._base.errors import SoptaError
from .._base.state_io import load_state, save_state

__all__ = ["KeptTrajectory", "load_trajectory", "save_trajectory", "trajectory_name"]

_KIND = "trajectory"
#: the largest trajectory file read back (a 1,000,000-step episode of 180 beams is ~720 MB)
_MAX_BYTES = 1 << 31


def trajectory_name(label: str | int) -> str:
    """The file name of a kept trajectory: ``greedy`` or a training episode's number."""
    return "trajectory-greedy.npz" if label == "greedy" else f"trajectory-episode-{label}.npz"


def save_trajectory(path: Path, record: Any, label: str | int) -> None:
    """Write the recorded episode ``record`` (``run_episode(..., record=True)``)."""
    if record.trajectory is None or record.observations is None or record.rewards is None:
        raise SoptaError(f"{path}: the episode was not recorded (run_episode(record=True))")
    save_state(
        path,
        kind=_KIND,
        name=str(label),
        arrays={
            "poses": np.asarray(record.trajectory, dtype=np.float64),
            "observations": np.asarray(record.observations, dtype=np.float32),
            "rewards": np.asarray(record.rewards, dtype=np.float64),
            "option_steps": np.asarray(record.option_steps, dtype=np.int64),
            "winners": np.asarray(record.winners, dtype=np.int64),
        },
        meta={
            "label": str(label),
            "options": list(record.option_names or []),
            "ret": float(record.ret),
            "reached_goal": bool(record.reached_goal),
        },
    )


@dataclass(frozen=True)
class KeptTrajectory:
    """A kept trajectory, read back and checked (see the module docstring)."""

    label: str
    poses: np.ndarray
    observations: np.ndarray
    rewards: np.ndarray
    option_steps: np.ndarray
    winners: np.ndarray
    options: tuple[str, ...]
    ret: float
    reached_goal: bool

    @property
    def steps(self) -> int:
        return len(self.rewards)

    def option_of_step(self) -> np.ndarray:
        """The decision in force at each step (n,)."""
        return np.repeat(np.arange(len(self.option_steps)), self.option_steps)


def load_trajectory(path: Path) -> KeptTrajectory:
    arrays, meta = load_state(path, kind=_KIND, max_bytes=_MAX_BYTES)
    try:
        poses, observations = arrays["poses"], arrays["observations"]
        rewards, option_steps, winners = (
            arrays["rewards"],
            arrays["option_steps"],
            arrays["winners"],
        )
    except KeyError as exc:
        raise SoptaError(f"{path}: a kept trajectory without {exc}") from None
    n, d = len(rewards), len(option_steps)
    options = tuple(str(o) for o in meta.get("options", []))
    problems = [
        f"poses has {len(poses)} rows for {n} steps" if poses.shape != (n + 1, 3) else "",
        f"observations has {len(observations)} rows" if len(observations) != n + 1 else "",
        f"option_steps add up to {int(option_steps.sum())}, not {n}"
        if int(option_steps.sum()) != n or (option_steps < 1).any()
        else "",
        f"winners has {len(winners)} entries for {d} decisions" if len(winners) != d + 1 else "",
        f"{len(options)} option names for {d} decisions" if len(options) != d else "",
    ]
    problem = "; ".join(p for p in problems if p)
    if problem:
        raise SoptaError(f"{path}: damaged trajectory: {problem}")
    return KeptTrajectory(
        label=str(meta.get("label", "")),
        poses=poses,
        observations=observations,
        rewards=rewards,
        option_steps=option_steps,
        winners=winners,
        options=options,
        ret=float(meta.get("ret", float(rewards.sum()))),
        reached_goal=bool(meta.get("reached_goal", False)),
    )
