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

from .._base.errors import SoptaError

__all__ = ["main"]


RUN_EPILOG = """\
examples:
  sopta run configs/paper.yaml                       the paper's experiment, results in runs/paper
  sopta run configs/paper.yaml runs=2 episodes=20    a quick look at the same experiment
  sopta run configs/paper.yaml --workers 2 --out runs/try
  sopta run configs/paper.yaml agent.learner.type=qnet agent.learner.lr=0.0005
  sopta run configs/paper.yaml --out runs/paper --resume   finish an interrupted run

overrides:
  KEY=VALUE sets a dotted key of the config, after extends: and before validation, so a bad
  value is reported like one in the file. VALUE is parsed as YAML: 5 is an int, 0.5 a float,
  true a bool, null is None, [64, 64] a list, {type: som} a mapping, anything else a string
  (quote it to force a string: name="'001'"). Setting a component's type
  (agent.feature_learner.type=som) replaces that whole section with the new type's defaults,
  so parameters of the old type cannot leak into the new one; set the new parameters after it.
  Conditions override keys under agent only: conditions.options.agent.learner.alpha=0.2.
"""


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the epilog's layout and fills ``{runners}`` with the installed runners."""

    def _expand_help(self, action: argparse.Action) -> str:
        text = super()._expand_help(action)
        if "{runners}" in text:
            text = text.replace("{runners}", _installed("runner"))
        return text


def _filled(text: str) -> str:
    """A command's description wrapped for the terminal (its epilog keeps its own layout)."""
    import textwrap

    return textwrap.fill(text, 88)


def _installed(kind: str) -> str:
    import warnings

    from .._config.registry import get_registry

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ", ".join(get_registry().components(kind)) or "none installed"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sopta",
        description="Self-organizing perceptual and temporal abstraction for robot RL.",
    )
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser(
        "run",
        help="run every condition x run of an experiment config",
        description="Run every condition x run of an experiment config; the results (episode "
        "logs, features, policies, summary.json, figures/) go to --out.",
        epilog=RUN_EPILOG,
        formatter_class=_HelpFormatter,
    )
    run.add_argument("config", type=Path, help="the experiment's YAML file")
    run.add_argument(
        "overrides", nargs="*", metavar="KEY=VALUE", help="dotted overrides (see below)"
    )
    run.add_argument("--out", type=Path, help="results directory (default runs/<name>)")
    run.add_argument(
        "--runner",
        metavar="TYPE",
        help="runner type instead of the config's (installed: {runners})",
    )
    run.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="parallel workers, for runners with a 'workers' setting (local); others say "
        "which setting to use instead",
    )
    again = run.add_mutually_exclusive_group()
    again.add_argument(
        "--resume",
        action="store_true",
        help="finish an interrupted run in --out (redoing anything that does not verify), or "
        "re-summarise a finished one",
    )
    again.add_argument(
        "--overwrite",
        action="store_true",
        help="start afresh in --out: the results already there are moved aside to "
        "OUT.replaced-<time> (never deleted)",
    )
    run.add_argument(
        "--conditions",
        help="run only these conditions (comma-separated names); each run's numbers are the "
        "same as in the whole experiment (seeds depend on the run only)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress display")

    validate = sub.add_parser(
        "validate",
        help="validate config files (exit 0 only if all are)",
        description=_filled(
            "Load each config file (extends:, overrides) and build every component "
            "once -- world and map, explorer, feature learner, control laws, learner, causal map "
            "-- so that a config that validates starts without a configuration error. Every "
            "error of a file is reported, each naming the file, line and dotted key; nothing "
            "is written. KEY=VALUE overrides apply to every file, as on sopta run's command "
            "line (or with --set)."
        ),
        epilog="examples:\n  sopta validate configs/paper.yaml configs/sopta.yaml\n"
        "  sopta validate configs/paper.yaml agent.learner.type=qnet runs=2\n"
        "  sopta validate configs/paper.yaml --set agent.learner.type=qnet",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    validate.add_argument(
        "files",
        nargs="+",
        type=Path,
        metavar="FILE_OR_KEY=VALUE",
        help="experiment config files, then any dotted overrides (as sopta run takes them)",
    )
    validate.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="dotted override applied to every file",
    )

    sub.add_parser(
        "schema",
        help="print the JSON Schema of experiment configs",
        description=_filled(
            "Print the JSON Schema of an experiment config for the plugins installed "
            "now (editors use it to complete and check YAML); docs/configuration.md is its "
            "readable form."
        ),
        epilog="example:\n  sopta schema > sopta.schema.json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )

    plugins = sub.add_parser("plugins", help="list registered components per kind")
    plugins.add_argument("--json", action="store_true", help="print JSON")

    bench = sub.add_parser("bench", help="run a benchmark (sim, features, agent, ...)")
    bench.add_argument("name", nargs="?", help="benchmark name; omit to list them")
    bench.add_argument("--json", action="store_true", help="print the records as JSON")
    bench.add_argument("--quick", action="store_true", help="a short smoke run")

    plot = sub.add_parser("plot", help="draw figures: 'plot DIR' or 'plot features FILE'")
    plot.add_argument("target", nargs="+", help="a results DIR, or: features FILE")
    plot.add_argument("--out", type=Path, help="output PNG (features) or directory")

    compare = sub.add_parser(
        "compare",
        help="compare conditions of finished experiments",
        description=_filled(
            "Read each results directory's summary.json: every condition's final "
            "return (mean, standard error, 95% interval over its independent units: the runs, or "
            "with feature_sets: K the K feature sets), and P(A > B) with a bootstrap interval for "
            "every pair of conditions. Conditions are labelled NAME, EXPERIMENT/NAME with several "
            "directories, or DIR/NAME when two experiments share a name; an interval that rests "
            "on fewer than 5 independent units is flagged."
        ),
        epilog="examples:\n  sopta compare runs/paper\n"
        "  sopta compare runs/paper runs/sopta --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    compare.add_argument("dirs", nargs="+", type=Path, help="results directories of sopta run")
    compare.add_argument("--json", action="store_true", help="print JSON")

    inspect = sub.add_parser(
        "inspect", help="diagnose the runs of a results directory (goals, loops, options)"
    )
    inspect.add_argument("dir", type=Path, help="a results directory written by sopta run")
    inspect.add_argument("--json", action="store_true", help="print JSON")
    inspect.add_argument(
        "--block", type=int, default=100, help="training episodes per goal-share block"
    )

    plan = sub.add_parser(
        "plan", help="reach a new goal by planning on each run's causal map (no learning)"
    )
    plan.add_argument("dir", type=Path, help="a results directory written by sopta run")
    plan.add_argument(
        "--goal-scan",
        metavar="X,Y[,DEG]",
        help="the goal as a scan the world takes at (X, Y) (four headings without DEG): the "
        "destination is the state whose recorded views match it best",
    )
    plan.add_argument(
        "--goal-odometry",
        metavar="X,Y",
        help="the goal in the robot's odometry frame (start pose at (0, 0), heading along x)",
    )
    plan.add_argument("--goal", metavar="X,Y", help="the goal in the map's frame (with --goal-by)")
    plan.add_argument(
        "--goal-by",
        choices=["pose"],
        help="pose: destinations by the simulator's mean pose of each state (a diagnostic)",
    )
    plan.add_argument(
        "--threshold",
        type=float,
        default=0.7,
        help="the least measured success of an edge the planner uses (default 0.7)",
    )
    plan.add_argument(
        "--cell",
        type=float,
        default=1.0,
        help="split each state by odometry cells of this many metres (0: plan over the "
        "states themselves; default 1)",
    )
    plan.add_argument("--condition", help="which condition (default: all with options)")
    plan.add_argument("--json", action="store_true", help="print JSON")

    causal = sub.add_parser(
        "map",
        help="a run's causal map: its size, and its picture on the world's map",
        description=_filled(
            "For one run (--run, default 0) of each condition with high-level "
            "actions: the size of the causal map it recorded (states, transitions, executions, "
            "the share of deterministic (state, option) pairs) and its picture, the option graph "
            "on the world's map with the greedy route, written to DIR/figures/ (taking DIR's "
            "lock) or to --out."
        ),
        epilog="examples:\n  sopta map runs/sopta\n  sopta map runs/sopta --run 3 --out map.png",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    causal.add_argument("dir", type=Path, help="a results directory written by sopta run")
    causal.add_argument("--run", type=int, default=0, help="which run (default 0)")
    causal.add_argument("--condition", help="which condition (default: all with options)")
    causal.add_argument("--out", type=Path, help="the picture's PNG (one condition)")
    causal.add_argument("--json", action="store_true", help="print JSON")

    replay = sub.add_parser(
        "replay",
        help="animate an episode a run kept (evaluation.keep_trajectories) on the world's map",
        description=_filled(
            "Animate one episode of one run from what the run recorded: the kept trajectory "
            "(evaluation.keep_trajectories: [greedy, K, ...] in the config) and the world's "
            "map. Each frame shows the robot, its laser beams, the option in force and the "
            "state it ended in, the steps and the return so far. docs/tracking.md."
        ),
        epilog="examples:\n  sopta replay runs/sopta --out greedy.gif\n"
        "  sopta replay runs/sopta --condition options --run 2 --episode 0 --out first.mp4",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    replay.add_argument("dir", type=Path, help="a results directory written by sopta run")
    replay.add_argument(
        "--out", type=Path, required=True, help="FILE.gif, FILE.mp4 (needs ffmpeg) or FILE.png"
    )
    replay.add_argument("--run", type=int, default=0, help="which run (default 0)")
    replay.add_argument("--condition", help="which condition (default: the first)")
    replay.add_argument(
        "--episode", default="greedy", help="'greedy' (default) or a training episode's number"
    )
    replay.add_argument("--fps", type=int, default=10, help="frames per second (default 10)")
    replay.add_argument(
        "--max-frames", type=int, default=120, help="at most this many frames (default 120)"
    )
    replay.add_argument(
        "--frame", type=int, help="with --out FILE.png: the step drawn (default: last)"
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from .._base.warnings import format_cli_warnings

    format_cli_warnings()
    parser = _parser()
    args, extra = parser.parse_known_args(argv)
    # dotted overrides may come after options too: `sopta run cfg.yaml --out d episodes=5`
    if args.command == "run" and all("=" in item and not item.startswith("-") for item in extra):
        args.overrides = [*args.overrides, *extra]
    elif extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    if args.version:
        from .._base.version import __version__

        print(f"sopta {__version__}")
        return 0
    if args.command is None:
        parser.print_help()
        return 0
    try:
        return int(_dispatch(args) or 0)
    except BrokenPipeError:
        # the reader closed the pipe (``sopta plugins --json | head -1``): stop quietly, as a
        # command killed by SIGPIPE would, and keep Python from complaining at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return 141
    except SoptaError as exc:
        print(f"sopta: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        import signal

        signum = int(getattr(exc, "signum", signal.SIGINT))  # Terminated: SIGTERM, SIGHUP
        by = "" if signum == signal.SIGINT else f" by {signal.Signals(signum).name}"
        hint = getattr(exc, "resume_hint", None)
        resume = f"; what finished is kept, and `{hint}` finishes the run" if hint else ""
        print(f"sopta: interrupted{by}{resume}", file=sys.stderr)
        return 128 + signum  # as if killed by the signal: 130 Ctrl-C, 143 SIGTERM, 129 SIGHUP
    except OSError as exc:
        # the file system refused (read-only, full, permissions, a file where a directory
        # must be): a bad request about a place, not a bug in sopta
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"sopta: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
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
        # `sopta validate cfg.yaml agent.world.start=...`: the overrides of `sopta run`
        files = [p for p in args.files if p.exists() or "=" not in str(p)]
        given = [str(p) for p in args.files if not p.exists() and "=" in str(p)]
        if not files:
            raise SoptaError("validate: no config file given (only overrides)")
        return _validate(files, [*given, *args.overrides])
    if command == "schema":
        from .._config.models import build_models
        from .._config.registry import get_registry

        schema = build_models(get_registry()).experiment.model_json_schema()
        print(json.dumps(schema, indent=2))
        return 0
    if command == "plugins":
        return _plugins(args.json)
    if command == "bench":
        return _bench(args.name, args.json, args.quick)
    if command == "run":
        from .commands import run_experiment_cli

        return run_experiment_cli(args)
    if command == "plot":
        from .commands import plot_cli

        return plot_cli(args.target, args.out)
    if command == "plan":
        from .plan import PlannerSettings, goal_request, plan_cli

        request = goal_request(
            goal=args.goal,
            goal_by=args.goal_by,
            goal_scan=args.goal_scan,
            goal_odometry=args.goal_odometry,
        )
        return plan_cli(
            args.dir,
            request,
            condition=args.condition,
            as_json=args.json,
            settings=PlannerSettings(
                threshold=args.threshold, odometry_cell=args.cell if args.cell > 0 else None
            ),
        )
    if command == "map":
        from .map import map_cli

        return map_cli(
            args.dir, run=args.run, condition=args.condition, out=args.out, as_json=args.json
        )
    if command == "replay":
        from .replay import replay_cli

        return replay_cli(
            args.dir,
            args.out,
            run=args.run,
            condition=args.condition,
            episode=args.episode,
            fps=args.fps,
            max_frames=args.max_frames,
            frame=args.frame,
        )
    if command == "inspect":
        from .inspect import inspect_cli

        return inspect_cli(args.dir, as_json=args.json, block=args.block)
    if command == "compare":
        from .commands import compare_cli

        return compare_cli(args.dirs, as_json=args.json)
    raise SoptaError(f"unknown command {command!r}")


def _validate(files: Sequence[Path], overrides: Sequence[str]) -> int:
    """Load each file and build every component once (worlds and their maps, explorers,
    feature learners, control laws, and the learner and causal map at the features' largest
    size): a config that validates starts without a configuration error."""
    from .._config.models import load_experiment
    from .._experiment.preflight import check_experiment
    from .._experiment.tracking import build_trackers

    failures = 0
    from .._base.warnings import point_warnings_at

    for path in files:
        point_warnings_at(str(path))
        try:
            experiment = load_experiment(path, overrides)
            check_experiment(experiment)
            build_trackers(experiment)  # a tracker whose package is missing, say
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
    from .._config.registry import get_registry

    registry = get_registry()
    rows = registry.describe()
    if as_json:
        print(json.dumps(rows, indent=2))
        return 0
    from rich.console import Console
    from rich.table import Table

    from .tables import add_name_column

    table = Table(title="sopta components")
    names = [f"{row['name']} (conflict)" if row["conflict"] else str(row["name"]) for row in rows]
    add_name_column(table, "kind", [str(row["kind"]) for row in rows])
    add_name_column(table, "name", names)
    add_name_column(table, "provider", [str(row["provider"]) for row in rows])
    for column in ("version", "description"):
        table.add_column(column)
    for row in rows:
        name = f"{row['name']} (conflict)" if row["conflict"] else row["name"]
        table.add_row(row["kind"], name, row["provider"], row["version"], row["description"])
    console = Console()
    console.print(table)
    for conflict in registry.conflicts():
        console.print(f"[red]conflict:[/red] {conflict.message}", markup=True, highlight=False)
    for message in registry.failures.values():
        console.print(f"[yellow]warning:[/yellow] {message}", highlight=False)
    return 0


def _bench(name: str | None, as_json: bool, quick: bool) -> int:
    from .._config.registry import get_registry
    from ..bench import machine_load

    benchmarks = get_registry().benchmarks()
    if name is None:
        if as_json:
            listing = [
                {
                    "name": bench_name,
                    "description": bench.spec.description,
                    "distribution": bench.provider.distribution,
                }
                for bench_name, bench in benchmarks.items()
            ]
            print(json.dumps({"benchmarks": listing}, indent=2))
            return 0
        for bench_name, bench in benchmarks.items():
            print(f"{bench_name:12s} {bench.spec.description}  [{bench.provider.distribution}]")
        return 0
    if name not in benchmarks:
        known = ", ".join(benchmarks) or "none"
        raise SoptaError(f"unknown benchmark {name!r}; known: {known}")
    before = machine_load()
    records = benchmarks[name].spec.run(quick)
    machine = {"before": before, "after": machine_load()}
    if as_json:
        from .._experiment.store import finite_json

        data = {
            "benchmark": name,
            "quick": quick,
            "machine": machine,
            "records": [r.as_dict() for r in records],
        }
        print(json.dumps(finite_json(data), indent=2, allow_nan=False))
        return 0
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"sopta bench {name}" + (" (quick)" if quick else ""))
    from .tables import add_name_column

    columns = ("name", "value", "spread", "unit", "baseline", "baseline value", "ratio")
    for column in columns:
        if column in ("name", "baseline"):
            add_name_column(table, column, [str(getattr(r, column) or "") for r in records])
        else:
            table.add_column(column, justify="left" if column == "unit" else "right")
    for r in records:
        table.add_row(
            r.name,
            _fmt(r.value),
            _spread(r.spread, r.repeats),
            r.unit,
            r.baseline or "",
            _fmt(r.baseline_value) if r.baseline_value is not None else "",
            f"{r.ratio:.2f}x" if r.ratio is not None else "",
        )
    console = Console()
    console.print(table)
    console.print(
        "spread: slowest..fastest of the repeats; the value is their median. Machine: "
        f"{before['cores']} cores, load average (1 min) {before['load_1m']:.2f} before and "
        f"{machine['after']['load_1m']:.2f} after (above the core count, benchmarks waited "
        "for a core)"
    )
    return 0


def _spread(spread: tuple[float, float] | None, repeats: int | None) -> str:
    if spread is None:
        return ""
    return f"{_fmt(spread[0])}..{_fmt(spread[1])} ({repeats})"


def _fmt(value: float) -> str:
    if value >= 1000:
        return f"{value:,.0f}"
    if value >= 10:
        return f"{value:.1f}"
    return f"{value:.3g}"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
