"""The ``sopta`` command line.

Every user error (bad config, missing file, broken plugin) ends as one ``sopta: error: ...``
message on stderr and exit status 2, never as a traceback. Set ``SOPTA_DEBUG=1`` to see the
traceback of unexpected errors.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from ._errors import SoptaError

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sopta",
        description="Self-organizing perceptual and temporal abstraction for robot RL.",
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser("run", help="run every condition x run of an experiment config")
    run.add_argument("config", type=Path)
    run.add_argument("overrides", nargs="*", help="dotted overrides, e.g. episodes=50")
    run.add_argument("--out", type=Path, help="results directory (default runs/<name>)")
    run.add_argument("--runner", help="runner type to use instead of the config's (local, ray)")
    run.add_argument("--workers", type=int, help="local runner: number of worker processes")
    run.add_argument("--resume", action="store_true", help="finish an interrupted run in --out")
    run.add_argument(
        "--conditions",
        help="run only these conditions (comma-separated names); each run's numbers are the "
        "same as in the whole experiment (seeds depend on the run only)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress display")

    validate = sub.add_parser("validate", help="validate config files (exit 0 only if all are)")
    validate.add_argument("files", nargs="+", type=Path)
    validate.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="dotted override applied to every file",
    )

    sub.add_parser("schema", help="print the JSON Schema of experiment configs")

    plugins = sub.add_parser("plugins", help="list registered components per kind")
    plugins.add_argument("--json", action="store_true", help="print JSON")

    bench = sub.add_parser("bench", help="run a benchmark (sim, features, agent, ...)")
    bench.add_argument("name", nargs="?", help="benchmark name; omit to list them")
    bench.add_argument("--json", action="store_true", help="print the records as JSON")
    bench.add_argument("--quick", action="store_true", help="a short smoke run")

    plot = sub.add_parser("plot", help="draw figures: 'plot DIR' or 'plot features FILE'")
    plot.add_argument("target", nargs="+", help="a results DIR, or: features FILE")
    plot.add_argument("--out", type=Path, help="output PNG (features) or directory")

    compare = sub.add_parser("compare", help="compare conditions of finished experiments")
    compare.add_argument("dirs", nargs="+", type=Path)
    compare.add_argument("--json", action="store_true")

    docs = sub.add_parser("docs", help="regenerate docs/configuration.md from the config models")
    docs.add_argument("--check", action="store_true", help="exit 1 if the file is stale")
    docs.add_argument("--out", type=Path, default=Path("docs/configuration.md"))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args, extra = parser.parse_known_args(argv)
    # dotted overrides may come after options too: `sopta run cfg.yaml --out d episodes=5`
    if args.command == "run" and all("=" in item and not item.startswith("-") for item in extra):
        args.overrides = [*args.overrides, *extra]
    elif extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    if args.version:
        from ._version import __version__

        print(f"sopta {__version__}")
        return 0
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(_dispatch(args) or 0)
    except SoptaError as exc:
        print(f"sopta: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sopta: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if os.environ.get("SOPTA_DEBUG"):
            raise
        print(
            f"sopta: internal error: {type(exc).__name__}: {exc} "
            "(rerun with SOPTA_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        return 1


def _dispatch(args: argparse.Namespace) -> int:
    command = args.command
    if command == "validate":
        return _validate(args.files, args.overrides)
    if command == "schema":
        from ._config import build_models
        from ._registry import get_registry

        schema = build_models(get_registry()).experiment.model_json_schema()
        print(json.dumps(schema, indent=2))
        return 0
    if command == "plugins":
        return _plugins(args.json)
    if command == "bench":
        return _bench(args.name, args.json, args.quick)
    if command == "docs":
        from ._docs import write_configuration_docs

        return write_configuration_docs(args.out, check=args.check)
    if command == "run":
        from ._commands import run_experiment_cli

        return run_experiment_cli(args)
    if command == "plot":
        from ._commands import plot_cli

        return plot_cli(args.target, args.out)
    if command == "compare":
        from ._commands import compare_cli

        return compare_cli(args.dirs, as_json=args.json)
    raise SoptaError(f"unknown command {command!r}")


def _validate(files: Sequence[Path], overrides: Sequence[str]) -> int:
    from ._config import load_experiment

    failures = 0
    for path in files:
        try:
            experiment = load_experiment(path, overrides)
        except SoptaError as exc:
            failures += 1
            print(f"{exc}", file=sys.stderr)
            continue
        names = ", ".join(experiment.conditions)
        print(f"{path}: ok (experiment {experiment.name!r}; conditions: {names})")
    if failures:
        print(f"sopta: error: {failures} of {len(files)} config(s) invalid", file=sys.stderr)
        return 2
    return 0


def _plugins(as_json: bool) -> int:
    from ._registry import get_registry

    registry = get_registry()
    rows = registry.describe()
    if as_json:
        print(json.dumps(rows, indent=2))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title="sopta components")
    for column in ("kind", "name", "provider", "version", "description"):
        table.add_column(column)
    for row in rows:
        table.add_row(row["kind"], row["name"], row["provider"], row["version"], row["description"])
    console = Console()
    console.print(table)
    for message in registry.failures.values():
        console.print(f"[yellow]warning:[/yellow] {message}")
    return 0


def _bench(name: str | None, as_json: bool, quick: bool) -> int:
    from ._registry import get_registry

    benchmarks = get_registry().benchmarks()
    if name is None:
        for bench_name, bench in benchmarks.items():
            print(f"{bench_name:12s} {bench.spec.description}  [{bench.provider.distribution}]")
        return 0
    if name not in benchmarks:
        known = ", ".join(benchmarks) or "none"
        raise SoptaError(f"unknown benchmark {name!r}; known: {known}")
    records = benchmarks[name].spec.run(quick)
    if as_json:
        print(json.dumps([r.as_dict() for r in records], indent=2))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"sopta bench {name}" + (" (quick)" if quick else ""))
    for column in ("name", "value", "unit", "baseline", "baseline value", "ratio"):
        table.add_column(
            column, justify="right" if column in ("value", "ratio", "baseline value") else "left"
        )
    for r in records:
        table.add_row(
            r.name,
            _fmt(r.value),
            r.unit,
            r.baseline or "",
            _fmt(r.baseline_value) if r.baseline_value is not None else "",
            f"{r.ratio:.2f}x" if r.ratio is not None else "",
        )
    Console().print(table)
    return 0


def _fmt(value: float) -> str:
    if value >= 1000:
        return f"{value:,.0f}"
    if value >= 10:
        return f"{value:.1f}"
    return f"{value:.3g}"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
