"""The numbers of docs/exploration.md from results directories of ``sopta run``.

For every condition of every directory given, from its finished runs (a run is finished when
its ``result.json`` exists, so a directory whose experiment is still going is reported on the
runs it has): the runs whose greedy episode reached the goal, the final return (the mean of
each run's last ``--window`` training episodes, as the summary's) with its Student-t 95%
interval over runs, the first training episode that reached the goal in each run (``-``
where none did), how many training episodes reached it, and the experiment's wall time where
``summary.json`` has it.

    .venv/bin/python tools/exploration_report.py runs/explore-umaze runs/paper-umaze
    .venv/bin/python tools/exploration_report.py --greedy-curve runs/goal-right

``--greedy-curve`` reports instead, from the greedy curve of ``evaluation.greedy_every=1``,
the training episodes (and the task job's wall time, the median over the runs that got
there) until each run's greedy policy first reached the goal.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

from sopta._analysis.stats import student_t_quantile


def run_numbers(run: Path, window: int) -> tuple[bool, float, int | None, int]:
    """(greedy reached the goal, final return, first goal episode or None, goal episodes)."""
    with (run / "episodes.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    reached = [int(row["episode"]) for row in rows if row["reached_goal"] == "True"]
    final = sum(float(row["ret"]) for row in rows[-window:]) / len(rows[-window:])
    greedy = json.loads((run / "result.json").read_text()).get("greedy", {})
    return bool(greedy.get("reached_goal")), final, (reached[0] if reached else None), len(reached)


def rows(directory: Path, window: int) -> list[str]:
    summary_path = directory / "summary.json"
    wall = (
        f"{json.loads(summary_path.read_text())['wall_s']:.0f}" if summary_path.is_file() else "-"
    )
    out = []
    for condition in sorted(p for p in (directory / "conditions").iterdir() if p.is_dir()):
        runs = sorted(
            (p for p in condition.glob("run-*") if (p / "result.json").is_file()),
            key=lambda p: int(p.name[4:]),
        )
        if not runs:
            continue
        numbers = [run_numbers(run, window) for run in runs]
        finals = [n[1] for n in numbers]
        mean = sum(finals) / len(finals)
        if len(finals) > 1:
            sd = math.sqrt(sum((f - mean) ** 2 for f in finals) / (len(finals) - 1))
            half = student_t_quantile(0.975, len(finals) - 1) * sd / math.sqrt(len(finals))
            interval = f"[{mean - half:.1f}, {mean + half:.1f}]"
        else:
            interval = "n/a"
        firsts = ", ".join("-" if n[2] is None else str(n[2]) for n in numbers)
        goals = sum(n[3] for n in numbers)
        episodes = sum(1 for run in runs for _ in (run / "episodes.csv").open()) - len(runs)
        greedy = sum(n[0] for n in numbers)
        out.append(
            f"| {directory.name} | {condition.name} | {greedy} of {len(runs)} | {mean:.1f} "
            f"{interval} | {firsts} | {goals} of {episodes} | {wall} |"
        )
    return out


def curve_rows(directory: Path) -> list[str]:
    """Per condition, from ``evaluation.greedy_every``'s greedy curve: the training episodes
    (and the task job's wall time) until the greedy policy first reached the goal, per run,
    and the runs whose greedy policy reached it after the last episode."""
    out = []
    for condition in sorted(p for p in (directory / "conditions").iterdir() if p.is_dir()):
        curves = [
            json.loads((run / "result.json").read_text()).get("greedy_curve")
            for run in sorted(condition.glob("run-*"), key=lambda p: int(p.name[4:]))
            if (run / "result.json").is_file()
        ]
        curves = [c for c in curves if c]
        if not curves:
            continue
        firsts = [c.get("first_goal_episode") for c in curves]
        walls = [c.get("first_goal_wall_s") for c in curves]
        found = sorted(f for f in firsts if f is not None)
        found_walls = sorted(w for w in walls if w is not None)
        last = sum(bool(c["points"][-1]["reached_goal"]) for c in curves)
        median = f"{found[len(found) // 2]}" if found else "-"
        median_wall = f"{found_walls[len(found_walls) // 2]:.2f}" if found_walls else "-"
        out.append(
            f"| {directory.name} | {condition.name} | {len(found)} of {len(curves)} | "
            f"{', '.join('-' if f is None else str(f) for f in firsts)} | {median} | "
            f"{median_wall} | {last} of {len(curves)} |"
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directories", nargs="+", type=Path)
    parser.add_argument("--window", type=int, default=50, help="final-return window (episodes)")
    parser.add_argument(
        "--greedy-curve",
        action="store_true",
        help="the greedy curve's first goal episode per run instead (evaluation.greedy_every)",
    )
    args = parser.parse_args()
    if args.greedy_curve:
        print(
            "| results | condition | runs whose greedy policy reached the goal | training "
            "episodes until it first did, per run | median | median wall s until then | "
            "greedy at the goal after the last episode |"
        )
        print("|---|---|---|---|---|---|---|")
        for directory in args.directories:
            for row in curve_rows(directory):
                print(row)
        return
    print(
        "| results | condition | greedy reaches the goal | final return [95% CI] | first "
        "training episode at the goal, per run | training episodes at the goal | wall s |"
    )
    print("|---|---|---|---|---|---|---|")
    for directory in args.directories:
        for row in rows(directory, args.window):
            print(row)


if __name__ == "__main__":
    main()
