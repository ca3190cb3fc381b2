"""``summary.json``: the aggregate of an experiment's complete runs, and its printed form."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ._errors import SoptaError
from ._store import ResultsStore, finite_json, read_json

__all__ = ["format_summary", "summarize_store"]


def summarize_store(
    store: ResultsStore,
    name: str,
    conditions: Sequence[str],
    runs: int,
    final_window: int,
    wall_s: float,
) -> dict[str, Any]:
    from ._stats import summarize

    out: dict[str, Any] = {"experiment": name, "wall_s": wall_s, "conditions": {}}
    for condition in conditions:
        finals, reached, decisions, steps, peeks = [], [], [], [], []
        episodes = 0
        for run in range(runs):
            if not store.run_done(condition, run):
                raise SoptaError(f"{store.run_dir(condition, run)}: run is not complete")
            log = store.read_episodes(condition, run)
            episodes = len(log["ret"])
            finals.append(float(log["ret"][-final_window:].mean()))
            peeks.append(float(log["peeks"].mean()) if episodes else 0.0)
            result = read_json(store.result_file(condition, run))
            greedy = result.get("greedy")
            if greedy is not None:
                reached.append(bool(greedy["reached_goal"]))
                if greedy["reached_goal"]:
                    decisions.append(greedy["decisions"])
                    steps.append(greedy["steps"])
        out["conditions"][condition] = {
            "runs": runs,
            "episodes": episodes,
            "final_return": summarize(np.array(finals)),
            "final_returns": finals,
            # lookahead calls per training episode, mean over the runs: the price of peeking
            "peeks_per_episode": float(np.mean(peeks)) if peeks else None,
            "greedy": {
                "reached_goal": float(np.mean(reached)) if reached else None,
                "decisions_to_goal": float(np.median(decisions)) if decisions else None,
                "steps_to_goal": float(np.median(steps)) if steps else None,
            },
        }
    return dict(finite_json(out))


def _num(value: float | None, spec: str = ".1f") -> str:
    return "n/a" if value is None else format(value, spec)


def format_summary(summary: dict[str, Any]) -> str:
    lines = [f"experiment {summary['experiment']}: wall time {summary['wall_s']:.1f} s"]
    for name, cond in summary["conditions"].items():
        fr = cond["final_return"]
        greedy = cond["greedy"]
        reach = greedy["reached_goal"]
        reach_text = f"{100 * reach:.0f}%" if reach is not None else "n/a"
        lo, hi = fr["ci95"]
        text = (
            f"  {name:>12s}: final return {_num(fr['mean'])} +- {_num(fr['se'])} "
            f"(95% CI {_num(lo)}..{_num(hi)}) over {cond['runs']} runs; "
            f"greedy policy reaches the goal in {reach_text} of runs"
        )
        if greedy["decisions_to_goal"] is not None:
            text += (
                f", median {greedy['decisions_to_goal']:.0f} decisions / "
                f"{greedy['steps_to_goal']:.0f} steps"
            )
        if cond.get("peeks_per_episode"):
            text += f"; {cond['peeks_per_episode']:.0f} peeks/episode"
        lines.append(text)
    return "\n".join(lines)
