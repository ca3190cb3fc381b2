"""``summary.json``: the aggregate of an experiment's complete runs, and its printed form."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .._base.errors import SoptaError
from .store import ResultsStore, finite_json, read_json

__all__ = ["format_summary", "summarize_store"]


def summarize_store(
    store: ResultsStore,
    name: str,
    conditions: Sequence[str],
    runs: int,
    final_window: int,
    wall_s: float,
    feature_sets: int | None = None,
) -> dict[str, Any]:
    """Every condition pooled over its runs and, with ``feature_sets: K``, per feature set
    under ``conditions.NAME.feature_sets.K`` with the same fields. With ``feature_sets: K`` the
    pooled interval is over the K feature sets (the runs that share one are not independent;
    ``interval_over`` and ``independent_units`` say which)."""
    out: dict[str, Any] = {"experiment": name, "wall_s": wall_s, "conditions": {}}
    for condition in conditions:
        records = [_run_record(store, condition, run, final_window) for run in range(runs)]
        entry = _aggregate(records, clusters=feature_sets)
        if feature_sets is not None:
            size = runs // feature_sets
            entry["feature_sets"] = {
                str(k): _aggregate(records[k * size : (k + 1) * size]) for k in range(feature_sets)
            }
        out["conditions"][condition] = entry
    return dict(finite_json(out))


def _run_record(store: ResultsStore, condition: str, run: int, final_window: int) -> dict[str, Any]:
    """What the summary needs of one complete run."""
    if not store.run_done(condition, run):
        raise SoptaError(f"{store.run_dir(condition, run)}: run is not complete")
    log = store.read_episodes(condition, run)
    result = read_json(store.result_file(condition, run))
    episodes = len(log["ret"])
    return {
        "episodes": episodes,
        "peeks": float(log["peeks"].mean()) if episodes else 0.0,
        "final_return": float(log["ret"][-final_window:].mean()),
        "final_goal_share": float(log["reached_goal"][-final_window:].mean()),
        "greedy_curve": result.get("greedy_curve"),
        "greedy": result.get("greedy"),
        "place_quality": result.get("place_quality"),
        "greedy_episodes": result.get("greedy_episodes"),
    }


def _aggregate(records: Sequence[dict[str, Any]], *, clusters: int | None = None) -> dict[str, Any]:
    """Pool run records: the final return's statistics, the share of the last training
    episodes that reached the goal, and the greedy episodes. With ``clusters`` K (the feature
    sets), the interval is the Student t interval over the K cluster means."""
    from .._analysis.stats import summarize, summarize_clusters

    finals = [r["final_return"] for r in records]
    greedy = [r["greedy"] for r in records if r["greedy"] is not None]
    reached = [g for g in greedy if g["reached_goal"]]
    if clusters is None:
        final_return, over, units = summarize(np.array(finals)), "runs", len(records)
    else:
        final_return = summarize_clusters(np.array(finals), clusters)
        over, units = "feature sets", clusters
    return {
        "runs": len(records),
        "episodes": records[-1]["episodes"] if records else 0,
        "final_return": final_return,
        # what the interval's independent units are, and how many: the runs, or with
        # feature_sets: K the K feature sets (their runs share features)
        "interval_over": over,
        "independent_units": units,
        **_few_units_warning(units, over),
        "final_returns": finals,
        "final_goal_share": float(np.mean([r["final_goal_share"] for r in records])),
        # lookahead calls per training episode, mean over the runs: the price of peeking
        "peeks_per_episode": float(np.mean([r["peeks"] for r in records])) if records else None,
        "greedy": {
            "reached_goal": float(np.mean([bool(g["reached_goal"]) for g in greedy]))
            if greedy
            else None,
            "decisions_to_goal": float(np.median([g["decisions"] for g in reached]))
            if reached
            else None,
            "steps_to_goal": float(np.median([g["steps"] for g in reached])) if reached else None,
            **_greedy_episodes_summary(records, clusters),
        },
        **_curve_summary([r["greedy_curve"] for r in records if r.get("greedy_curve")]),
        **_place_summary([r["place_quality"] for r in records if r.get("place_quality")]),
    }


#: the place-quality figures the summary pools (medians over runs)
PLACE_FIGURES = (
    "position_spread_m",
    "heading_spread_deg",
    "top_next_share",
    "view_loglik",
    "view_loglik_winner",
)


def _place_summary(qualities: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Runs with high-level actions: each place-quality figure, the median over the runs
    (``sopta._analysis.places.place_quality`` says what each one is)."""
    if not qualities:
        return {}
    pooled: dict[str, Any] = {"runs": len(qualities)}
    for key in PLACE_FIGURES:
        values = [q[key] for q in qualities if q.get(key) is not None]
        pooled[key] = float(np.median(values)) if values else None
    return {"place_quality": pooled}


def _greedy_episodes_summary(
    records: Sequence[dict[str, Any]], clusters: int | None = None
) -> dict[str, Any]:
    """With ``evaluation.greedy_episodes: N``: each run's share of its N greedy episodes that
    reached the goal, and the mean share over runs with its Student t 95% interval (clipped to
    [0, 1]); ``reached_goal`` above stays the share of runs whose first greedy episode did.
    With ``clusters`` K (``feature_sets: K``) the interval is over the K feature sets' mean
    shares, as the final return's is: runs that share a feature set are not independent."""
    from .._analysis.stats import summarize, summarize_clusters

    evaluations = [r["greedy_episodes"] for r in records if r.get("greedy_episodes")]
    if not evaluations:
        return {}
    shares = [float(np.mean([e["reached_goal"] for e in ev["episodes"]])) for ev in evaluations]
    if clusters is None:
        stats, over, units = summarize(np.array(shares)), "runs", len(shares)
    else:
        stats, over, units = (
            summarize_clusters(np.array(shares), clusters),
            "feature sets",
            clusters,
        )
    lo, hi = stats["ci95"]
    return {
        "episodes_per_run": len(evaluations[0]["episodes"]),
        "starts": evaluations[0]["starts"],
        "goal_share": {
            "mean": stats["mean"],
            "se": stats["se"],
            "ci95": [float(np.clip(lo, 0.0, 1.0)), float(np.clip(hi, 0.0, 1.0))],
            "interval_over": over,
            "independent_units": units,
        },
        "goal_shares": shares,
    }


def _few_units_warning(units: int, over: str) -> dict[str, Any]:
    """``{"warning": ...}`` when an interval rests on fewer than ``MIN_UNITS`` units."""
    from .._analysis.stats import MIN_UNITS

    if units >= MIN_UNITS:
        return {}
    return {
        "warning": f"the 95% interval rests on {units} independent {over} (fewer than "
        f"{MIN_UNITS}): it is not reliable"
    }


def _curve_summary(curves: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """With ``evaluation.greedy_every``: the share of runs whose greedy policy reached the goal
    during training, and the median training episodes and wall seconds until it first did
    (over those runs)."""
    if not curves:
        return {}
    firsts = [c for c in curves if c["first_goal_episode"] is not None]
    return {
        "greedy_during_training": {
            "every": curves[0]["every"],
            "runs_reaching_goal": len(firsts) / len(curves),
            "first_goal_episode": float(np.median([c["first_goal_episode"] for c in firsts]))
            if firsts
            else None,
            "first_goal_wall_s": float(np.median([c["first_goal_wall_s"] for c in firsts]))
            if firsts
            else None,
        }
    }


def _num(value: float | None, spec: str = ".1f") -> str:
    return "n/a" if value is None else format(value, spec)


def format_summary(summary: dict[str, Any]) -> str:
    lines = [f"experiment {summary['experiment']}: wall time {summary['wall_s']:.1f} s"]
    for name, cond in summary["conditions"].items():
        lines.append(_condition_line(name, cond, width=12))
        for k, entry in cond.get("feature_sets", {}).items():
            lines.append(_condition_line(f"feature set {k}", entry, width=16))
    return "\n".join(lines)


def _condition_line(name: str, cond: dict[str, Any], *, width: int) -> str:
    fr = cond["final_return"]
    greedy = cond["greedy"]
    reach = greedy["reached_goal"]
    reach_text = f"{100 * reach:.0f}%" if reach is not None else "n/a"
    lo, hi = fr["ci95"]
    text = (
        f"  {name:>{width}s}: final return {_num(fr['mean'])} +- {_num(fr['se'])} "
        f"(95% CI {_num(lo)}..{_num(hi)}) over {cond['runs']} runs"
    )
    if cond.get("interval_over", "runs") != "runs":
        text += f" (interval over {cond['independent_units']} {cond['interval_over']})"
    text += "; "
    share = cond.get("final_goal_share")
    if share is not None:
        text += f"{100 * share:.0f}% of the final episodes reach the goal; "
    text += f"greedy policy reaches the goal in {reach_text} of runs"
    if greedy["decisions_to_goal"] is not None:
        text += (
            f", median {greedy['decisions_to_goal']:.0f} decisions / "
            f"{greedy['steps_to_goal']:.0f} steps"
        )
    text += _greedy_share_text(greedy)
    if cond.get("peeks_per_episode"):
        text += f"; {cond['peeks_per_episode']:.0f} peeks/episode"
    places = cond.get("place_quality")
    if places is not None and places["position_spread_m"] is not None:
        text += (
            f"; where options end in one state spreads {places['position_spread_m']:.2f} m / "
            f"{_num(places['heading_spread_deg'], '.0f')} deg, "
            f"{100 * (places['top_next_share'] or 0):.0f}% go to the most frequent next state"
        )
    during = cond.get("greedy_during_training")
    if during is not None and during["first_goal_episode"] is not None:
        text += (
            f"; greedy first reaches it after a median {during['first_goal_episode']:.0f} "
            f"episodes ({during['first_goal_wall_s']:.1f} s) in "
            f"{100 * during['runs_reaching_goal']:.0f}% of runs"
        )
    if cond.get("warning"):
        text += f" [warning: {cond['warning']}]"
    return text


def _greedy_share_text(greedy: dict[str, Any]) -> str:
    """With more than one greedy episode per run: the share of them reaching the goal."""
    share = greedy.get("goal_share")
    if share is None or greedy["episodes_per_run"] < 2:
        return ""
    lo, hi = share["ci95"]
    # one run has no interval (null in summary.json, NaN before it is written)
    known = lo is not None and hi is not None and np.isfinite(lo) and np.isfinite(hi)
    interval = f" (95% CI {100 * lo:.0f}..{100 * hi:.0f}%)" if known else ""
    starts = "random starts" if greedy["starts"] == "random" else "the start"
    return (
        f" and {100 * share['mean']:.0f}%{interval} of {greedy['episodes_per_run']} greedy "
        f"episodes per run from {starts}"
    )
