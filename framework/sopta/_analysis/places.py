"""Place quality: are the learner's states places? Measured on one run.

Three numbers tell a place from a view (issue 16): where options end in one state, the
positions and headings should not spread (a place is somewhere); what an option does from a
state should be the same every time (a place has one neighbour per direction); and the state
model should predict the next view well on episodes it did not learn from. The first two come
from the run's causal map (whose states are the learner's states: places where a place model
is used, else winners); the third from held-out episodes at the causal level.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .._runtime.causal_map import CausalMap
from .._runtime.places import PlaceModel, ViewEpisode, WinnerCounts, view_log_likelihood
from .diagnostics import option_statistics

__all__ = ["HELD_OUT_EVERY", "place_quality", "split_held_out"]

#: every HELD_OUT_EVERY-th training episode (the last of each group) is held out of the
#: reference view model's counts and scored
HELD_OUT_EVERY = 5


def split_held_out(
    episodes: Sequence[ViewEpisode],
) -> tuple[list[ViewEpisode], list[ViewEpisode]]:
    """(fit, held out): episode i is held out when ``i % HELD_OUT_EVERY == HELD_OUT_EVERY - 1``."""
    fit = [e for i, e in enumerate(episodes) if i % HELD_OUT_EVERY != HELD_OUT_EVERY - 1]
    held = [e for i, e in enumerate(episodes) if i % HELD_OUT_EVERY == HELD_OUT_EVERY - 1]
    return fit, held


def place_quality(
    causal_map: CausalMap | None,
    task_episodes: Sequence[ViewEpisode],
    *,
    n_views: int,
    n_options: int,
    places: PlaceModel | None = None,
    explored: Sequence[ViewEpisode] = (),
    min_count: int = 5,
) -> dict[str, Any]:
    """The place-quality figures of one run.

    Args:
        causal_map: the run's causal map (its states are the learner's states).
        task_episodes: the run's training episodes at the causal level, in order.
        n_views, n_options: sizes of the view model.
        places: the run's place model (None: the learner's state is the winner).
        explored: the episodes the place model was fitted on.

    Returns ``position_spread_m`` and ``heading_spread_deg`` (medians over states reached at
    least ``min_count`` times), ``top_next_share`` (share of executions that went to the most
    frequent next state of their (state, option)), ``view_loglik`` (mean log-probability of
    the next view per held-out execution under the run's state model: the place model, or
    first-order winner counts fitted on the other training episodes), ``view_loglik_winner``
    (the winner counts' on the same episodes, fitted on the same data as the place model) and
    ``held_out_executions``.
    """
    out: dict[str, Any] = {
        "position_spread_m": None,
        "heading_spread_deg": None,
        "top_next_share": None,
        "states": None,
    }
    if causal_map is not None:
        stats = option_statistics(causal_map, min_count=min_count)
        out.update(
            position_spread_m=stats.position_std_median,
            heading_spread_deg=None
            if stats.heading_std_median is None
            else float(np.degrees(stats.heading_std_median)),
            top_next_share=stats.top_outcome_share,
            states=sum(1 for s in stats.states if s["count"] >= min_count),
        )
    fit, held = split_held_out(task_episodes)
    reference = WinnerCounts(n_views, n_options)
    reference.fit(explored if places is not None else fit, np.random.default_rng(0))
    out["view_loglik_winner"] = view_log_likelihood(reference, held)
    out["view_loglik"] = (
        view_log_likelihood(places, held) if places is not None else out["view_loglik_winner"]
    )
    out["held_out_executions"] = int(sum(e.executions for e in held))
    return out
