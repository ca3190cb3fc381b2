"""Budgets that do not do what they seem to: said before a run, and after its features.

A user who shortens an experiment from the command line (``runs=2 episodes=20``) shortens the
task, not the exploration that learns the features (``agent.explorer.steps``); an
``evaluation.final_window`` longer than ``episodes`` averages every episode; and a feature
learner that can grow (GNG) and never reaches its largest size in a short exploration makes
every larger size the same experiment (``max_nodes: 40`` and ``80`` give identical runs).
None of these is an error; each is said: :func:`budget_line` before the run, a
:class:`BudgetWarning` for the others.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import Any

from .._config.models import ResolvedExperiment

__all__ = ["BudgetWarning", "budget_line", "check_budgets", "warn_unreached_sizes"]


class BudgetWarning(UserWarning):
    """A budget of the config does not change what it seems to change."""


def _feature_sections(experiment: ResolvedExperiment) -> dict[str, Any]:
    """One agent config per distinct feature set (world, explorer, feature learner)."""
    distinct: dict[str, Any] = {}
    for agent in experiment.conditions.values():
        key = "".join(
            getattr(agent, part).model_dump_json()
            for part in ("world", "explorer", "feature_learner")
        )
        distinct.setdefault(key, agent)
    return distinct


def budget_line(experiment: ResolvedExperiment) -> str:
    """What the run will do: runs x episodes of each condition, and the exploration of each
    feature set, which ``runs`` and ``episodes`` do not shorten."""
    config = experiment.config
    per_run = config.feature_sets if config.feature_sets is not None else config.runs
    kinds = _feature_sections(experiment)
    sets = per_run * len(kinds)
    steps = {getattr(agent.explorer, "steps", None) for agent in kinds.values()}
    walked = (
        f"{next(iter(steps)):,} exploration steps each (agent.explorer.steps)"
        if len(steps) == 1 and None not in steps
        else "each explored as its agent.explorer says"
    )
    return (
        f"sopta: budget: {len(experiment.conditions)} condition(s) x {config.runs} run(s) x "
        f"{config.episodes} episode(s); {sets} feature set(s) learned first, {walked}: runs= "
        "and episodes= do not shorten the exploration"
    )


def check_budgets(experiment: ResolvedExperiment) -> None:
    """Warn about a final window longer than the episodes."""
    config = experiment.config
    window, episodes = config.evaluation.final_window, config.episodes
    if window > episodes:
        warnings.warn(
            f"evaluation.final_window is {window}, more than the {episodes} episodes: the "
            f"final return is the mean of all {episodes} episodes of each run, not of the last "
            f"{window}",
            BudgetWarning,
            stacklevel=2,
        )


def warn_unreached_sizes(
    reports: Mapping[str, list[dict[str, Any]]], conditions: Mapping[str, tuple[str, ...]]
) -> None:
    """After the feature jobs: warn where a feature learner that can grow stayed below its
    largest size in every feature set (``reports``: feature hash -> the sets' reports)."""
    for fhash, sets in reports.items():
        grown = [r.get("units") for r in sets]
        largest = [r.get("max_units") for r in sets]
        if not sets or None in grown or None in largest or len(set(largest)) != 1:
            continue
        most, limit = max(int(n) for n in grown if n is not None), int(largest[0] or 0)
        if most < limit:
            steps = max(int(r.get("steps") or 0) for r in sets)
            users = ", ".join(conditions.get(fhash, ())) or fhash
            warnings.warn(
                f"features of {users}: the feature learner grew to at most {most} of its "
                f"{limit} units in {steps:,} exploration steps: any largest size above {most} "
                "is the same experiment at this exploration budget",
                BudgetWarning,
                stacklevel=2,
            )
