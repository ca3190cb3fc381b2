"""The result commands of the CLI: ``sopta run``, ``sopta plot`` and ``sopta compare``."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .._base.errors import SoptaError
from .._base.warnings import point_warnings_at
from .._config.models import ResolvedExperiment, load_experiment
from .._config.registry import Registry, get_registry
from .._experiment.budgets import budget_line
from .._experiment.driver import run_experiment
from .._experiment.results_figures import draw_figures
from .._experiment.store import ResultsStore, read_json
from .._experiment.summary import format_summary
from .._experiment.summary_check import check_summary
from .writing import writing_into

__all__ = ["compare_cli", "compare_runs", "plot_cli", "run_experiment_cli", "runner_overrides"]


def run_experiment_cli(args: argparse.Namespace) -> int:
    overrides = runner_overrides(args.runner, list(args.overrides))
    if args.workers is not None:
        overrides += _workers_overrides(args.config, overrides, args.workers)
    point_warnings_at(str(args.config))
    experiment = load_experiment(args.config, overrides)
    if getattr(args, "conditions", None):
        experiment = _select_conditions(experiment, args.conditions.split(","))
    out = args.out or Path("runs") / experiment.name
    # without a terminal the progress is a line per finished job (not the live display)
    quiet = args.quiet
    if not quiet:
        print(budget_line(experiment), file=sys.stderr)
    try:
        summary = run_experiment(
            experiment, out, resume=args.resume, quiet=quiet, overwrite=args.overwrite
        )
    except KeyboardInterrupt as exc:
        if Path(out).is_dir():  # what finished is kept: say how to finish the rest
            exc.resume_hint = _resume_command(args, out)  # type: ignore[attr-defined]
        raise
    print(format_summary(summary))
    print(f"results in {out} (summary.json, figures/)")
    return 0


def _resume_command(args: argparse.Namespace, out: Path) -> str:
    """The command that finishes an interrupted ``sopta run``: the same config, overrides and
    conditions, into the same directory, with ``--resume``."""
    import shlex

    words = ["sopta", "run", str(args.config), *args.overrides]
    if args.runner:
        words += ["--runner", args.runner]
    if args.workers is not None:
        words += ["--workers", str(args.workers)]
    if getattr(args, "conditions", None):
        words += ["--conditions", args.conditions]
    return shlex.join([*words, "--out", str(out), "--resume"])


def runner_overrides(runner: str | None, overrides: list[str]) -> list[str]:
    """The overrides of ``sopta run --runner NAME KEY=VALUE...``: the runner the command line
    picked comes first, so that every ``runner.*`` override applies to it and is validated by
    its model (after them, ``runner.type=NAME`` would replace the section and drop them). A
    ``runner.type=`` override that names another runner contradicts ``--runner``."""
    if not runner:
        return overrides
    for assignment in overrides:
        key, _, value = assignment.partition("=")
        if key.strip() == "runner.type" and value.strip() != runner:
            raise SoptaError(
                f"--runner {runner} and the override {assignment!r} name different runners: "
                "give one"
            )
    return [f"runner.type={runner}", *overrides]


def _workers_overrides(config: Path, overrides: list[str], workers: int) -> list[str]:
    """The overrides ``--workers N`` stands for: the runner's ``workers`` (and its type, when
    the config takes the default runner without naming it). A runner without a ``workers``
    setting gets a clear error naming the settings it has."""
    experiment = load_experiment(config, overrides)
    runner = experiment.config.runner
    fields = type(runner).model_fields
    if "workers" not in fields:
        settings = ", ".join(f"runner.{name}" for name in fields if name != "type") or "none"
        raise SoptaError(
            f"--workers {workers}: the {runner.type!r} runner has no 'workers' setting, so its "
            f"parallelism is set otherwise; its settings: {settings} (e.g. "
            f"{_parallel_hint(runner.type, fields)})"
        )
    named = isinstance(experiment.raw.get("runner"), dict) and "type" in experiment.raw["runner"]
    return ([] if named else [f"runner.type={runner.type}"]) + [f"runner.workers={workers}"]


def _parallel_hint(name: str, fields: dict[str, Any]) -> str:
    for field in ("local_num_cpus", "num_cpus", "max_workers", "processes"):
        if field in fields:
            return f"sopta run CONFIG runner.{field}=N"
    return f"see docs/runners.md for the {name!r} runner"


def _select_conditions(experiment: ResolvedExperiment, names: list[str]) -> ResolvedExperiment:
    """The experiment restricted to ``names``: a smaller experiment of its own (its own config
    hash), whose runs give the numbers the same conditions give in the whole one."""
    wanted = [name.strip() for name in names if name.strip()]
    unknown = [name for name in wanted if name not in experiment.conditions]
    if unknown or not wanted:
        raise SoptaError(
            f"--conditions: unknown condition(s) {', '.join(unknown) or '(none given)'}; "
            f"{experiment.path or 'the config'} has {', '.join(experiment.conditions)}"
        )
    raw = experiment.config.conditions
    config = experiment.config.model_copy(
        update={"conditions": {name: raw[name] for name in wanted if name in raw}}
    )
    return dataclasses.replace(
        experiment,
        config=config,
        conditions={name: experiment.conditions[name] for name in wanted},
    )


def plot_cli(target: Sequence[str], out: Path | None) -> int:
    if target[0] == "features":
        if len(target) != 2:
            raise SoptaError("usage: sopta plot features FILE [--out PNG]")
        return _plot_features(get_registry(), Path(target[1]), out)
    for item in target:
        store = ResultsStore(Path(item))
        plugins = store.read_experiment()["config"].get("plugins")
        # --out: there (one sub-directory per results directory when there are several)
        figures = None if out is None else (out if len(target) == 1 else out / Path(item).name)
        with writing_into(store, figures):
            for path in draw_figures(store, get_registry(plugins), figures):
                print(path)
    return 0


def _plot_features(registry: Registry, path: Path, out: Path | None) -> int:
    from .._analysis.figures import plot_prototypes
    from .._base.state_io import load_state

    _, meta = load_state(path, kind="feature_learner")  # refuses foreign/corrupted files
    name = str(meta["sopta_component"])
    component = registry.get("feature_learner", name)
    if component.spec.load is None:
        raise SoptaError(f"feature learner {name!r} cannot load saved features")
    features = component.spec.load(path)
    angles = np.linspace(-np.pi / 2, np.pi / 2, features.dim)
    max_range = float(np.max(features.prototypes)) if features.n_units else 1.0
    target = out or path.with_suffix(".png")
    plot_prototypes(
        features.prototypes,
        angles,
        max_range,
        target,
        title=f"{features.n_units} prototypes ({name})",
    )
    print(target)
    return 0


def _known(value: float | None) -> bool:
    """Whether a number read from sopta's JSON is available: ``null`` (and NaN) is not (see
    docs/runners.md, "Missing numbers")."""
    return value is not None and bool(np.isfinite(value))


def _number(value: float | None, spec: str = ".1f") -> str:
    return format(value, spec) if value is not None and _known(value) else "n/a"


def compare_runs(dirs: Sequence[Path]) -> dict[str, Any]:
    """The data of ``sopta compare``: each condition's final return (mean, se, ci95), runs and
    greedy statistics (followed, for ``feature_sets: K``, by one row per feature set, marked with
    its ``feature_set``), and the probability of improvement of every pair of conditions."""
    from .._analysis.stats import MIN_UNITS, probability_of_improvement

    rows: list[dict[str, Any]] = []
    finals: dict[str, np.ndarray] = {}
    clusters: dict[str, int | None] = {}
    summaries = []
    for directory in dirs:
        summary_file = directory / "summary.json"
        if not summary_file.is_file():
            raise SoptaError(f"{directory}: no summary.json (run not finished?)")
        summaries.append(check_summary(summary_file, read_json(summary_file)))
    for summary, prefix in zip(summaries, _prefixes(dirs, summaries), strict=True):
        for name, cond in summary["conditions"].items():
            label = name if prefix is None else f"{prefix}/{name}"
            finals[label] = np.array(cond["final_returns"])
            # with feature_sets: K the runs that share a feature set are not independent
            over = cond.get("interval_over", "runs")
            clusters[label] = cond.get("independent_units") if over == "feature sets" else None
            rows.append(
                {
                    "condition": label,
                    "feature_set": None,
                    **cond["final_return"],
                    "runs": cond["runs"],
                    "final_goal_share": cond.get("final_goal_share"),
                    "greedy": cond["greedy"],
                    "interval_over": over,
                    **({"warning": cond["warning"]} if cond.get("warning") else {}),
                }
            )
            for k, entry in cond.get("feature_sets", {}).items():
                rows.append(
                    {
                        "condition": f"{label} [feature set {k}]",
                        "feature_set": int(k),
                        **entry["final_return"],
                        "runs": entry["runs"],
                        "final_goal_share": entry.get("final_goal_share"),
                        "greedy": entry["greedy"],
                    }
                )
    pairs: list[dict[str, Any]] = []
    labels = list(finals)
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            poi = probability_of_improvement(
                finals[a],
                finals[b],
                reps=2000,
                seed=0,
                x_clusters=clusters[a],
                y_clusters=clusters[b],
            )
            pair: dict[str, Any] = {"a": a, "b": b, **poi}
            units = min(clusters[a] or len(finals[a]), clusters[b] or len(finals[b]))
            if units < MIN_UNITS:
                pair["warning"] = (
                    f"the interval rests on {units} independent unit(s) on one side (fewer "
                    f"than {MIN_UNITS}): it is not reliable"
                )
            pairs.append(pair)
    return {"conditions": rows, "probability_of_improvement": pairs}


def _prefixes(dirs: Sequence[Path], summaries: Sequence[dict[str, Any]]) -> list[str | None]:
    """What labels each directory's conditions: nothing for one directory, the experiment's
    name for several, and the directory itself where two experiments share a name (their
    runs would otherwise be pooled under one label)."""
    if len(dirs) == 1:
        return [None]
    names = [str(summary["experiment"]) for summary in summaries]
    if len(set(names)) == len(names):
        return list(names)
    paths = [str(directory) for directory in dirs]
    if len(set(paths)) != len(paths):
        twice = sorted({p for p in paths if paths.count(p) > 1})
        raise SoptaError(f"compare: directory given more than once: {', '.join(twice)}")
    return [
        path if names.count(name) > 1 else name for name, path in zip(names, paths, strict=True)
    ]


def compare_cli(dirs: Sequence[Path], *, as_json: bool = False) -> int:
    import json

    data = compare_runs(dirs)
    rows, pairs = data["conditions"], data["probability_of_improvement"]
    grids = grid_tables(dirs)
    if grids:
        data["grids"] = grids
    if as_json:
        from .._experiment.store import finite_json

        print(json.dumps(finite_json(data), indent=2, allow_nan=False))
        return 0
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from .tables import add_name_column

    table = Table(title="final return (mean over the last episodes of each run)")
    add_name_column(table, "condition", [row["condition"] for row in rows])
    columns = ("runs", "mean", "se", "95% CI", "final episodes at goal")
    for column in (*columns, "greedy reaches goal"):
        table.add_column(column)
    for row in rows:
        reach = row["greedy"]["reached_goal"]
        share = row.get("final_goal_share")
        low, high = row["ci95"]
        table.add_row(
            escape(row["condition"]),  # "[feature set 0]" is not rich markup
            str(row["runs"]),
            _number(row["mean"]),
            _number(row["se"]),
            f"[{_number(low)}, {_number(high)}]" if _known(low) else "n/a (one run)",
            f"{100 * share:.0f}%" if share is not None else "n/a",
            f"{100 * reach:.0f}%" if reach is not None else "n/a",
        )
    console = Console()
    console.print(table)
    if pairs:
        poi_table = Table(title="probability of improvement P(A > B) over runs")
        add_name_column(poi_table, "A", [pair["a"] for pair in pairs])
        add_name_column(poi_table, "B", [pair["b"] for pair in pairs])
        for column in ("P(A > B)", "95% CI"):
            poi_table.add_column(column)
        for pair in pairs:
            poi_table.add_row(
                escape(pair["a"]),
                escape(pair["b"]),
                f"{pair['p']:.3f}",
                f"[{pair['ci95'][0]:.3f}, {pair['ci95'][1]:.3f}]",
            )
        console.print(poi_table)
    for grid in grids:
        console.print(_grid_table(grid))
    for line in _reliability_warnings(rows, pairs):
        console.print(escape(line))
    return 0


def _reliability_warnings(rows: list[dict[str, Any]], pairs: list[dict[str, Any]]) -> list[str]:
    """The intervals that rest on too few independent units, said once each for the
    conditions and for the pairs, with how many (``--json`` names each)."""
    from .._analysis.stats import MIN_UNITS

    lines = []
    weak = [row["condition"] for row in rows if row.get("warning")]
    weak_pairs = [pair for pair in pairs if pair.get("warning")]
    if len(weak) == 1:  # one is said as it is
        row = next(row for row in rows if row.get("warning"))
        lines.append(f"warning: {row['condition']}: {row['warning']}")
    elif weak:
        shown = ", ".join(weak[:3]) + (", ..." if len(weak) > 3 else "")
        lines.append(
            f"warning: the 95% intervals of {len(weak)} of {len(rows)} rows rest on fewer than "
            f"{MIN_UNITS} independent units (runs or feature sets): they are not reliable "
            f"({shown}; --json names each)"
        )
    if len(weak_pairs) == 1:
        pair = weak_pairs[0]
        lines.append(f"warning: P({pair['a']} > {pair['b']}): {pair['warning']}")
    elif weak_pairs:
        lines.append(
            f"warning: {len(weak_pairs)} of {len(pairs)} probability-of-improvement intervals "
            f"rest on fewer than {MIN_UNITS} independent units on one side: they are not "
            "reliable (--json names each)"
        )
    return lines


def grid_tables(dirs: Sequence[Path]) -> list[dict[str, Any]]:
    """The grid of each experiment run with ``sweep:`` (docs/configs.md, "Grids"): its keys,
    and one row per grid condition that ran with its base condition, its value of each key
    (absent: the key does not apply to it) and its final return and greedy statistics; the
    grid conditions that did not run (``sopta run --conditions`` chose others) under
    ``not_run``."""
    grids = []
    for directory in dirs:
        summary = read_json(directory / "summary.json")
        grid = summary.get("grid")
        if not isinstance(grid, dict):
            continue
        rows = []
        not_run = []
        for name, point in grid["conditions"].items():
            cond = summary["conditions"].get(name)
            if cond is None:  # left out by `sopta run --conditions`: compare what ran
                not_run.append(name)
                continue
            rows.append(
                {
                    "condition": name,
                    "base": point["condition"],
                    "values": point["values"],
                    "runs": cond["runs"],
                    "final_return": cond["final_return"],
                    "greedy_reached_goal": cond["greedy"]["reached_goal"],
                }
            )
        if rows:
            grids.append(
                {
                    "experiment": summary["experiment"],
                    "keys": grid["keys"],
                    "rows": rows,
                    "not_run": not_run,
                }
            )
    return grids


def _grid_table(grid: dict[str, Any]) -> Any:
    """A grid as a table: a column per sweep key ("-": the key does not apply to that row)."""
    from rich.markup import escape
    from rich.table import Table

    ran = len(grid["rows"])
    of = f" ({ran} of {ran + len(grid['not_run'])} ran)" if grid.get("not_run") else ""
    table = Table(title=f"grid of {grid['experiment']}: final return per grid condition{of}")
    crossed = any(row["base"] is not None for row in grid["rows"])
    keys = [key.removeprefix("agent.") for key in grid["keys"]]
    table.add_column("grid condition", no_wrap=True)
    for column in (*(["condition"] if crossed else []), *keys):
        table.add_column(escape(column))
    for column in ("runs", "mean", "95% CI", "greedy reaches goal"):
        table.add_column(column)
    for row in grid["rows"]:
        values = [_grid_value(row["values"], key) for key in grid["keys"]]
        low, high = row["final_return"]["ci95"]
        reach = row["greedy_reached_goal"]
        table.add_row(
            escape(row["condition"]),
            *([escape(str(row["base"]))] if crossed else []),
            *(escape(v) for v in values),
            str(row["runs"]),
            _number(row["final_return"]["mean"]),
            f"[{_number(low)}, {_number(high)}]" if _known(low) else "n/a (one run)",
            f"{100 * reach:.0f}%" if reach is not None else "n/a",
        )
    return table


def _grid_value(values: dict[str, Any], key: str) -> str:
    """A sweep value as YAML would show it; "-" where the key does not apply."""
    import json

    if key not in values:
        return "-"
    value = values[key]
    return value if isinstance(value, str) else json.dumps(value)
