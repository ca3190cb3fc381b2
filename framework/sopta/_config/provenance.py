"""Which agent a number in the docs was measured with: the resolved-config hash.

A measured table or number in README.md or docs/ carries a marker beside it::

    <!-- measured: config=configs/ablations/no_privileges.yaml condition=options
         resolved_sha256=... commit=48b7501 -->

``resolved_sha256`` is the sha256 of the condition's agent as the config resolves it (every
default filled in, after ``extends:`` and the marker's ``override=KEY=VALUE`` entries), so a
config that later resolves to another agent (a default changed, a file edited) no longer
matches, and tests/test_doc_provenance.py says which number no longer describes what its
command runs. Print a hash to record::

    python -m sopta._config.provenance configs/sopta.yaml options [KEY=VALUE ...]

and check every marker of the docs with ``python -m sopta._config.provenance --check``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from .._base.errors import ConfigError, SoptaError
from .models import load_experiment

__all__ = ["Marker", "check_markers", "markers", "resolved_agent_sha256"]

#: ``<!-- measured: key=value ... -->``, possibly over several lines
_MARKER = re.compile(r"<!--\s*measured:(.*?)-->", re.DOTALL)
_REQUIRED = ("config", "condition", "resolved_sha256", "commit")
_FENCED = re.compile(r"^```.*?^```", re.DOTALL | re.MULTILINE)


@dataclass(frozen=True, slots=True)
class Marker:
    """One ``measured:`` marker: where it is and what it says."""

    where: str  # path:line
    config: str
    condition: str
    resolved_sha256: str
    commit: str
    overrides: tuple[str, ...] = ()


def resolved_agent_sha256(config: str | Path, condition: str, overrides: Sequence[str] = ()) -> str:
    """The sha256 of ``condition``'s resolved agent in ``config`` (JSON, sorted keys)."""
    experiment = load_experiment(config, overrides)
    if condition not in experiment.conditions:
        raise ConfigError(
            f"{config}: no condition {condition!r} (it has {', '.join(experiment.conditions)})"
        )
    agent = experiment.conditions[condition].model_dump(mode="json")
    blob = json.dumps(agent, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def markers(text: str, source: str = "<text>") -> list[Marker]:
    """Every ``measured:`` marker of a document; a malformed one raises SoptaError saying
    where and what is missing."""
    found = []
    # a marker shown in a fenced code block is an example, not a claim: blank the blocks out
    # (keeping their newlines, so that the lines of the others stay where they are)
    text = _FENCED.sub(lambda m: "\n" * m.group(0).count("\n"), text)
    for match in _MARKER.finditer(text):
        line = text.count("\n", 0, match.start()) + 1
        where = f"{source}:{line}"
        fields: dict[str, str] = {}
        overrides: list[str] = []
        for token in match.group(1).split():
            key, sep, value = token.partition("=")
            if not sep or not value:
                raise SoptaError(f"{where}: measured marker: {token!r} is not key=value")
            if key == "override":
                overrides.append(value)
            elif key in fields:
                raise SoptaError(f"{where}: measured marker: {key} given twice")
            else:
                fields[key] = value
        missing = [k for k in _REQUIRED if k not in fields]
        unknown = sorted(set(fields) - set(_REQUIRED))
        if missing or unknown:
            raise SoptaError(
                f"{where}: measured marker: "
                + "; ".join(
                    ([f"missing {', '.join(missing)}"] if missing else [])
                    + ([f"unknown {', '.join(unknown)}"] if unknown else [])
                )
            )
        found.append(
            Marker(
                where,
                config=fields["config"],
                condition=fields["condition"],
                resolved_sha256=fields["resolved_sha256"],
                commit=fields["commit"],
                overrides=tuple(overrides),
            )
        )
    return found


def check_markers(root: Path, documents: Sequence[Path]) -> list[str]:
    """A line per marker of ``documents`` whose config no longer resolves to the agent its
    number was measured with (or does not resolve at all); empty when every one matches."""
    problems = []
    for path in documents:
        for marker in markers(path.read_text(encoding="utf-8"), str(path.relative_to(root))):
            command = " ".join(
                [
                    "python -m sopta._config.provenance",
                    marker.config,
                    marker.condition,
                    *marker.overrides,
                ]
            )
            try:
                now = resolved_agent_sha256(
                    root / marker.config, marker.condition, marker.overrides
                )
            except SoptaError as exc:
                problems.append(f"{marker.where}: {marker.config} does not resolve: {exc}")
                continue
            if now != marker.resolved_sha256:
                problems.append(
                    f"{marker.where}: measured at commit {marker.commit} with "
                    f"{marker.config} condition {marker.condition} resolving to "
                    f"{marker.resolved_sha256[:12]}..., which now resolves to {now[:12]}...: "
                    "the number no longer describes what its command runs (rerun it and "
                    f"record `{command}`, or name a config that still resolves to it)"
                )
    return problems


def documents(root: Path) -> list[Path]:
    """README.md and every page of docs/."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m sopta._config.provenance",
        description="Print the resolved-agent hash of a config's condition (for a doc's "
        "`<!-- measured: ... -->` marker), or check every marker of README.md and docs/.",
    )
    parser.add_argument("config", nargs="?", help="the experiment's YAML file")
    parser.add_argument("condition", nargs="?", help="its condition")
    parser.add_argument("overrides", nargs="*", metavar="KEY=VALUE")
    parser.add_argument("--check", action="store_true", help="check the docs' markers")
    parser.add_argument("--root", type=Path, default=Path.cwd(), help="the repository")
    args = parser.parse_args(argv)
    try:
        if args.check:
            problems = check_markers(args.root, documents(args.root))
            for problem in problems:
                print(problem, file=sys.stderr)
            return 1 if problems else 0
        if args.config is None or args.condition is None:
            parser.error("give CONFIG and CONDITION, or --check")
        sha = resolved_agent_sha256(args.config, args.condition, args.overrides)
    except SoptaError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    overrides = "".join(f" override={o}" for o in args.overrides)
    print(
        f"<!-- measured: config={args.config} condition={args.condition}{overrides} "
        f"resolved_sha256={sha} commit=COMMIT -->"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
