"""The result commands of the CLI: ``sopta run``, ``sopta plot`` and ``sopta compare``."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._config import ResolvedExperiment, load_experiment
from ._errors import SoptaError
from ._experiment import run_experiment
from ._registry import Registry, get_registry
from ._results_figures import draw_figures
from ._store import ResultsStore, read_json
from ._summary import format_summary

__all__ = ["compare_cli", "plot_cli", "run_experiment_cli"]


def run_experiment_cli(args: argparse.Namespace) -> int:
    overrides = list(args.overrides)
    if args.runner:
        overrides.append(f"runner.type={args.runner}")
    if args.workers is not None:
        overrides.append(f"runner.workers={args.workers}")
    experiment = load_experiment(args.config, overrides)
    if getattr(args, "conditions", None):
        experiment = _select_conditions(experiment, args.conditions.split(","))
    out = args.out or Path("runs") / experiment.name
    quiet = args.quiet or not sys.stderr.isatty()
    summary = run_experiment(experiment, out, resume=args.resume, quiet=quiet)
    print(format_summary(summary))
    print(f"results in {out} (summary.json, figures/)")
    return 0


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
        if not store.is_experiment():
            raise SoptaError(f"{item}: not a sopta results directory (no experiment.json)")
        plugins = read_json(store.experiment_file)["config"].get("plugins")
        for path in draw_figures(store, get_registry(plugins)):
            print(path)
    return 0


def _plot_features(registry: Registry, path: Path, out: Path | None) -> int:
    from ._figures import plot_prototypes
    from ._state_io import load_state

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


def compare_cli(dirs: Sequence[Path], *, as_json: bool = False) -> int:
    import json

    from ._stats import probability_of_improvement

    rows: list[dict[str, Any]] = []
    finals: dict[str, np.ndarray] = {}
    for directory in dirs:
        summary_file = directory / "summary.json"
        if not summary_file.is_file():
            raise SoptaError(f"{directory}: no summary.json (run not finished?)")
        summary = read_json(summary_file)
        for name, cond in summary["conditions"].items():
            label = name if len(dirs) == 1 else f"{summary['experiment']}/{name}"
            finals[label] = np.array(cond["final_returns"])
            rows.append(
                {
                    "condition": label,
                    **cond["final_return"],
                    "runs": cond["runs"],
                    "greedy": cond["greedy"],
                }
            )
    pairs: list[dict[str, Any]] = []
    labels = list(finals)
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            poi = probability_of_improvement(finals[a], finals[b], reps=2000, seed=0)
            pairs.append({"a": a, "b": b, **poi})
    if as_json:
        print(json.dumps({"conditions": rows, "probability_of_improvement": pairs}, indent=2))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title="final return (mean over the last episodes of each run)")
    for column in ("condition", "runs", "mean", "se", "95% CI", "greedy reaches goal"):
        table.add_column(column)
    for row in rows:
        reach = row["greedy"]["reached_goal"]
        table.add_row(
            row["condition"],
            str(row["runs"]),
            f"{row['mean']:.1f}",
            f"{row['se']:.1f}",
            f"[{row['ci95'][0]:.1f}, {row['ci95'][1]:.1f}]",
            f"{100 * reach:.0f}%" if reach is not None else "n/a",
        )
    console = Console()
    console.print(table)
    if pairs:
        poi_table = Table(title="probability of improvement P(A > B) over runs")
        for column in ("A", "B", "P(A > B)", "95% CI"):
            poi_table.add_column(column)
        for pair in pairs:
            poi_table.add_row(
                pair["a"],
                pair["b"],
                f"{pair['p']:.3f}",
                f"[{pair['ci95'][0]:.3f}, {pair['ci95'][1]:.3f}]",
            )
        console.print(poi_table)
    return 0
