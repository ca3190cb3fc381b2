"""``sopta replay DIR``: an episode of a run, animated on the world's map.

Reads only what the run recorded: the kept trajectory of the episode
(``evaluation.keep_trajectories``; ``_experiment/trajectories.py``) -- the robot's pose, its
sensation and reward at every step, each option and the state it ended in -- and the world's
map, drawn by the world's own ``World.draw`` (so a third party's world animates too; the
world is rebuilt from the experiment's recorded config and checked input files, as ``sopta
map`` does). Nothing is simulated again. Each frame shows the map, the path so far, the robot,
its laser beams (the recorded ranges, when the sensor has beam angles), the option in force
and the state it ended in, the steps and the return so far. ``.gif`` is written with Pillow;
``.mp4`` needs ffmpeg on PATH; ``.png`` writes one frame (``--frame``).
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from .._base.errors import SoptaError
from .._config.models import build_models
from .._config.registry import get_registry
from .._experiment.assembly import build_world
from .._experiment.recorded import recorded_experiment
from .._experiment.store import ResultsStore
from .._experiment.trajectories import KeptTrajectory, load_trajectory, trajectory_name

__all__ = ["replay_cli"]

_FORMATS = (".gif", ".mp4", ".png")


def _label(episode: str) -> str | int:
    if episode == "greedy":
        return "greedy"
    try:
        value = int(episode)
    except ValueError:
        raise SoptaError(
            f"--episode {episode!r}: 'greedy' or a training episode's number (0-based)"
        ) from None
    if value < 0:
        raise SoptaError(f"--episode {episode}: episode numbers start at 0")
    return value


def find_trajectory(
    store: ResultsStore, meta: dict[str, Any], condition: str, run: int, label: str | int
) -> Path:
    """The kept trajectory file of (condition, run, episode), or a SoptaError that says what
    the run kept and how to keep the one asked for."""
    directory = store.run_dir(condition, run)
    problem = store.run_problem(condition, run)
    if problem is not None:
        raise SoptaError(f"{directory}: run is not complete: {problem}")
    files = store.read_result(condition, run)["files"]
    name = trajectory_name(label)
    if name not in files:
        kept = sorted(f for f in files if f.startswith("trajectory-"))
        what = "the greedy episode" if label == "greedy" else f"training episode {label}"
        shown = ", ".join(kept) if kept else "none"
        keep = "greedy" if label == "greedy" else str(label)
        raise SoptaError(
            f"{directory}: the run kept no trajectory of {what} (kept: {shown}). A run keeps "
            f"the episodes named in its config: add evaluation: {{keep_trajectories: [{keep}]}} "
            "('greedy' and/or training episode numbers) and run the experiment again (into a "
            "new --out: the option is part of the experiment)"
        )
    return directory / name


def replay_cli(
    directory: Path,
    out: Path,
    *,
    run: int = 0,
    condition: str | None = None,
    episode: str = "greedy",
    fps: int = 10,
    max_frames: int = 120,
    frame: int | None = None,
) -> int:
    suffix = out.suffix.lower()
    if suffix not in _FORMATS:
        raise SoptaError(f"--out {out}: write a .gif, an .mp4 or a .png (one frame)")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise SoptaError(f"--out {out}: an .mp4 needs ffmpeg on PATH (none found); write a .gif")
    if fps < 1 or max_frames < 2:
        raise SoptaError("--fps must be at least 1 and --max-frames at least 2")
    store = ResultsStore(directory)
    meta, config_dir = recorded_experiment(store, "sopta replay")
    resolved = meta["config"]["conditions_resolved"]
    if condition is None:
        condition = next(iter(resolved))
    elif condition not in resolved:
        raise SoptaError(f"{directory}: no condition {condition!r}; it has {', '.join(resolved)}")
    runs = int(meta["config"]["runs"])
    if not 0 <= run < runs:
        raise SoptaError(f"--run {run}: {directory} has {runs} run(s), numbered 0..{runs - 1}")
    label = _label(episode)
    trajectory = load_trajectory(find_trajectory(store, meta, condition, run, label))
    registry = get_registry(meta["config"].get("plugins"))
    world = build_world(
        build_models(registry).agent.model_validate(resolved[condition]), registry, config_dir
    )
    title = f"{meta['experiment']}: {condition}, run {run}, " + (
        "greedy episode" if label == "greedy" else f"training episode {label}"
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    frames = _animate(world, trajectory, title, out, fps, max_frames, frame)
    print(f"{out}: {frames} frame(s) of {trajectory.steps} steps")
    return 0


def frame_steps(steps: int, max_frames: int) -> np.ndarray:
    """The steps shown: every one when they fit, else evenly spaced, the first and last kept."""
    if steps + 1 <= max_frames:
        return np.arange(steps + 1)
    return np.unique(np.linspace(0, steps, max_frames).round().astype(np.int64))


def _animate(
    world: Any,
    trajectory: KeptTrajectory,
    title: str,
    out: Path,
    fps: int,
    max_frames: int,
    still: int | None,
) -> int:
    from matplotlib import animation
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    fig = Figure(figsize=(6.4, 5.0), dpi=72)
    ax = fig.add_subplot()
    try:
        world.draw(ax)
    except NotImplementedError:
        raise SoptaError(
            f"world {type(world).__name__} cannot draw its map (World.draw): nothing to animate on"
        ) from None
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    poses = trajectory.poses
    returns = np.concatenate([[0.0], np.cumsum(trajectory.rewards)])
    decision = trajectory.option_of_step()
    angles = getattr(getattr(world, "sensor", None), "angles", None)
    beams = angles is not None and trajectory.observations.shape[1] == len(angles)
    (path_line,) = ax.plot([], [], "-", color="tab:blue", lw=1.2, alpha=0.8)
    beam_lines = ax.plot([], [], "-", color="tab:red", lw=0.4, alpha=0.5)[0] if beams else None
    robot = Polygon(np.zeros((3, 2)), closed=True, color="black", zorder=5)
    ax.add_patch(robot)
    # the numbers go below the map, where they never hide the robot
    fig.subplots_adjust(left=0.08, right=0.98, top=0.93, bottom=0.25)
    text = fig.text(0.08, 0.02, "", va="bottom", ha="left", fontsize=8, family="monospace")
    size = 0.18 * max(np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim())) / 10

    def draw(step: int) -> None:
        x, y, theta = poses[step]
        path_line.set_data(poses[: step + 1, 0], poses[: step + 1, 1])
        tip = [x + 2 * size * np.cos(theta), y + 2 * size * np.sin(theta)]
        left = [x + size * np.cos(theta + 2.5), y + size * np.sin(theta + 2.5)]
        right = [x + size * np.cos(theta - 2.5), y + size * np.sin(theta - 2.5)]
        robot.set_xy(np.array([tip, left, right]))
        if beam_lines is not None and angles is not None:
            ranges = trajectory.observations[step].astype(np.float64)
            ends_x = x + ranges * np.cos(theta + angles)
            ends_y = y + ranges * np.sin(theta + angles)
            xs = np.column_stack([np.full_like(ends_x, x), ends_x, np.full_like(ends_x, np.nan)])
            ys = np.column_stack([np.full_like(ends_y, y), ends_y, np.full_like(ends_y, np.nan)])
            beam_lines.set_data(xs.ravel(), ys.ravel())
        # the option in force: the one that takes the next step (the last one at the end)
        d = int(decision[min(step, trajectory.steps - 1)]) if trajectory.steps else 0
        option = trajectory.options[d] if trajectory.options else "-"
        lines = [
            f"step {step}/{trajectory.steps}  return so far {returns[step]:9.2f}",
            f"decision {d + 1}/{len(trajectory.options)}: {option}",
            f"  from state {int(trajectory.winners[d])}, ends in state "
            f"{int(trajectory.winners[d + 1])}",
        ]
        if step == trajectory.steps:
            lines.append("goal reached" if trajectory.reached_goal else "episode over")
        text.set_text("\n".join(lines))

    if out.suffix.lower() == ".png":
        step = trajectory.steps if still is None else still
        if not 0 <= step <= trajectory.steps:
            raise SoptaError(f"--frame {step}: the episode has steps 0..{trajectory.steps}")
        draw(step)
        fig.savefig(out)
        return 1
    steps = frame_steps(trajectory.steps, max_frames)
    writer: Any = (
        animation.PillowWriter(fps=fps)
        if out.suffix.lower() == ".gif"
        else animation.FFMpegWriter(fps=fps)
    )
    with writer.saving(fig, str(out), dpi=fig.dpi):
        for step in steps:
            draw(int(step))
            writer.grab_frame()
    return len(steps)
