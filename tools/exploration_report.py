"""The numbers of docs/exploration.md from results directories of ``sopta run``.

For every condition of every directory given: the share of runs whose greedy episode reached
the goal, the final return (mean of each run's last ``evaluation.final_window`` episodes) with
its Student-t 95% interval over runs (both from ``summary.json``), the first training
episode that reached the goal in each run (from its ``episodes.csv``; ``-`` where none did),
how many training episodes reached it, and the experiment's wall time.

    .venv/bin/python tools/exploration_report.py runs/explore-umaze runs/paper-umaze
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path


def first_goals(run: Path) -> tuple[int | None, int]:
    """The first training episode of ``run`` that reached the goal, and how many did."""
    with (run / "episodes.csv").open() as handle:
        reached = [
            int(row["episode"]) for row in csv.DictReader(handle) if row["reached_goal"] == "True"
        ]
    return (reached[0] if reached else None), len(reached)


def rows(directory: Path) -> list[str]:
    summary = json.loads((directory / "summary.json").read_text())
    out = []
    for name, condition in summary["conditions"].items():
        firsts, goals = [], 0
        runs = sorted(
            (directory / "conditions" / name).glob("run-*"), key=lambda p: int(p.name[4:])
        )
        for run in runs:
            first, count = first_goals(run)
            firsts.append("-" if first is None else str(first))
            goals += count
        final = condition["final_return"]
        low, high = final["ci95"]
        interval = "n/a" if low is None else f"[{low:.1f}, {high:.1f}]"
        greedy = condition["greedy"]["reached_goal"]
        out.append(
            f"| {directory.name} | {name} | {round(greedy * len(runs))} of {len(runs)} | "
            f"{final['mean']:.1f} {interval} | {', '.join(firsts)} | {goals} of "
            f"{len(runs) * condition['episodes']} | {summary['wall_s']:.0f} |"
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directories", nargs="+", type=Path)
    args = parser.parse_args()
    print(
        "| results | condition | greedy reaches the goal | final return [95% CI] | first "
        "training episode at the goal, per run | training episodes at the goal | wall s |"
    )
    print("|---|---|---|---|---|---|---|")
    for directory in args.directories:
        for row in rows(directory):
            print(row)


if __name__ == "__main__":
    main()
