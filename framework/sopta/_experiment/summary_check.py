"""What ``sopta compare`` requires of a summary.json before it reads a number from it.

``compare`` reads summaries that may come from anywhere (a colleague's directory, an edited
copy), with no result files beside them to verify against. So every field it reads is checked
for its type and for what it can be: a count of runs is a whole number of at least 1 and is
the number of final returns listed; a share lies in [0, 1]; a return is a finite number. A
summary that fails is refused naming the file and the field, never printed as "-5 runs" or
"700%", and never an internal error.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .._base.errors import SoptaError

__all__ = ["check_summary"]


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _optional_number(value: Any) -> bool:
    return value is None or _is_number(value)


def _share(value: Any) -> bool:
    return value is None or (_is_number(value) and 0.0 <= value <= 1.0)


def _entry_problem(entry: Any) -> str | None:
    """What is wrong with one condition's (or feature set's) entry, as a field and a reason."""
    if not isinstance(entry, dict):
        return ": not an object"
    runs = entry.get("runs")
    if not isinstance(runs, int) or isinstance(runs, bool) or runs < 1:
        return f".runs: {runs!r} is not a count of at least 1"
    finals = entry.get("final_returns")
    if not isinstance(finals, list) or not all(_is_number(v) for v in finals):
        return ".final_returns: not a list of finite numbers"
    if len(finals) != runs:
        return f".final_returns: {len(finals)} values for {runs} runs"
    stats = entry.get("final_return")
    if not isinstance(stats, dict):
        return ".final_return: not an object"
    for name in ("mean", "se"):
        if not _optional_number(stats.get(name)):
            return f".final_return.{name}: {stats.get(name)!r} is not a number"
    ci95 = stats.get("ci95")
    if not (isinstance(ci95, list) and len(ci95) == 2 and all(_optional_number(v) for v in ci95)):
        return ".final_return.ci95: not a pair of numbers"
    if not _share(entry.get("final_goal_share")):
        return f".final_goal_share: {entry.get('final_goal_share')!r} is not a share in [0, 1]"
    greedy = entry.get("greedy")
    if not isinstance(greedy, dict):
        return ".greedy: not an object"
    if not _share(greedy.get("reached_goal")):
        return f".greedy.reached_goal: {greedy.get('reached_goal')!r} is not a share in [0, 1]"
    for name in ("decisions_to_goal", "steps_to_goal"):
        value = greedy.get(name)
        if not (value is None or (_is_number(value) and value >= 0)):
            return f".greedy.{name}: {value!r} is not a count"
    return None


def check_summary(path: Path, summary: Any) -> dict[str, Any]:
    """``summary`` (read from ``path``) if it holds every field compare reads, each plausible;
    otherwise a SoptaError naming the file and the field."""

    def refuse(why: str) -> SoptaError:
        return SoptaError(f"{path}: not a usable sopta summary: {why}")

    if not isinstance(summary, dict):
        raise refuse(f"a JSON {type(summary).__name__}, not an object")
    if not isinstance(summary.get("experiment"), str):
        raise refuse("no 'experiment' name")
    conditions = summary.get("conditions")
    if not isinstance(conditions, dict) or not conditions:
        raise refuse("no 'conditions'")
    for name, entry in conditions.items():
        problem = _entry_problem(entry)
        if problem is not None:
            raise refuse(f"conditions.{name}{problem}")
        sets = entry.get("feature_sets", {})
        if not isinstance(sets, dict):
            raise refuse(f"conditions.{name}.feature_sets: not an object")
        for k, sub in sets.items():
            if not str(k).isdigit():
                raise refuse(f"conditions.{name}.feature_sets: {k!r} is not a feature set index")
            problem = _entry_problem(sub)
            if problem is not None:
                raise refuse(f"conditions.{name}.feature_sets.{k}{problem}")
    return summary
