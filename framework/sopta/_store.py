"""The results store: one directory per experiment, plain files, no server.

Layout of DIR::

    experiment.json              resolved config, plugin versions, sopta version, config hash
    config.yaml                  the resolved config, for people
    features/<hash>/run-<r>.npz  the learned feature set of run r (shared by the conditions
                                 whose world, explorer and feature learner are identical)
    features/<hash>/run-<r>.json exploration report
    conditions/<name>/run-<r>/
        episodes.csv             one row per episode, appended and flushed episode by episode
        policy.*                 the learner's final state
        greedy.json              the greedy evaluation episode, with its trajectory
        result.json              written last (atomically): the run is complete iff it exists
    summary.json                 written at the end (atomically)
    figures/*.png

A run without ``result.json`` is incomplete: ``--resume`` discards it and runs it again from
its seed, which reproduces exactly the numbers an uninterrupted run would have written. Only
complete runs reach the aggregate, so a half-written row never does.
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from ._errors import SoptaError
from ._state_io import atomic_write_bytes

__all__ = ["EPISODE_FIELDS", "ResultsStore", "finite_json", "read_json", "write_json"]

EPISODE_FIELDS = (
    "episode",
    "ret",
    "steps",
    "decisions",
    "collisions",
    "reached_goal",
    "wall_s",
    "peeks",  # lookahead calls (OptionContext.peek): free looks no real robot has
)


def finite_json(data: Any) -> Any:
    """NaN/inf (e.g. the standard error of a single run) become null: strict JSON has no NaN."""
    if isinstance(data, float) and not np.isfinite(data):
        return None
    if isinstance(data, dict):
        return {key: finite_json(value) for key, value in data.items()}
    if isinstance(data, (list, tuple)):
        return [finite_json(value) for value in data]
    return data


def write_json(path: Path, data: Any) -> None:
    """Write strict JSON atomically."""
    text = json.dumps(finite_json(data), indent=2, allow_nan=False)
    atomic_write_bytes(path, (text + "\n").encode())


def read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SoptaError(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:
        raise SoptaError(f"{path}: unreadable or corrupted JSON ({exc})") from None


class ResultsStore:
    """Paths and integrity rules of one experiment directory."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    # -- experiment-level -----------------------------------------------------------------
    @property
    def experiment_file(self) -> Path:
        return self.root / "experiment.json"

    def is_experiment(self) -> bool:
        return self.experiment_file.is_file()

    def open(self, meta: dict[str, Any], *, resume: bool) -> bool:
        """Prepare the directory; return True when resuming existing work.

        Refuses a non-empty directory without ``resume``, and on resume refuses a directory
        that holds a different experiment (another config hash)."""
        nonempty = self.root.exists() and any(self.root.iterdir())
        if nonempty:
            if not resume:
                what = "an experiment" if self.is_experiment() else "other files"
                raise SoptaError(
                    f"{self.root} is not empty (it holds {what}); pass --resume to finish the "
                    f"experiment there, or choose another --out"
                )
            if not self.is_experiment():
                raise SoptaError(
                    f"{self.root}: cannot resume: no experiment.json "
                    "(not a sopta results directory)"
                )
            existing = read_json(self.experiment_file)
            if existing.get("config_hash") != meta["config_hash"]:
                raise SoptaError(
                    f"{self.root}: cannot resume: it holds experiment "
                    f"{existing.get('experiment')!r} with another config (hash "
                    f"{existing.get('config_hash')} != {meta['config_hash']}); "
                    "choose another --out"
                )
            return True
        self.root.mkdir(parents=True, exist_ok=True)
        write_json(self.experiment_file, meta)
        return False

    # -- features ---------------------------------------------------------------------------
    def feature_file(self, feature_hash: str, run: int) -> Path:
        return self.root / "features" / feature_hash / f"run-{run}.npz"

    def feature_report_file(self, feature_hash: str, run: int) -> Path:
        return self.root / "features" / feature_hash / f"run-{run}.json"

    def features_done(self, feature_hash: str, run: int) -> bool:
        return (
            self.feature_file(feature_hash, run).is_file()
            and self.feature_report_file(feature_hash, run).is_file()
        )

    # -- runs ---------------------------------------------------------------------------------
    def run_dir(self, condition: str, run: int) -> Path:
        return self.root / "conditions" / condition / f"run-{run}"

    def result_file(self, condition: str, run: int) -> Path:
        return self.run_dir(condition, run) / "result.json"

    def run_done(self, condition: str, run: int) -> bool:
        path = self.result_file(condition, run)
        if not path.is_file():
            return False
        try:
            read_json(path)
        except SoptaError:
            return False
        return True

    def reset_run(self, condition: str, run: int) -> Path:
        """Discard an incomplete run and return its fresh directory."""
        directory = self.run_dir(condition, run)
        if directory.exists():
            shutil.rmtree(directory)
        directory.mkdir(parents=True)
        return directory

    def episodes_file(self, condition: str, run: int) -> Path:
        return self.run_dir(condition, run) / "episodes.csv"

    def read_episodes(
        self, condition: str, run: int, *, complete_only: bool = True
    ) -> dict[str, np.ndarray]:
        """The episode log of a run as column arrays; partial last lines are ignored."""
        path = self.episodes_file(condition, run)
        rows: list[dict[str, str]] = []
        if path.is_file():
            with path.open(newline="", encoding="utf-8") as handle:
                text = handle.read()
            lines = text.splitlines(keepends=True)
            if lines and not lines[-1].endswith("\n"):
                lines = lines[:-1]  # a row cut by a crash
            reader = csv.DictReader(lines)
            for row in reader:
                if None in row.values() or len(row) != len(EPISODE_FIELDS):
                    break
                rows.append(row)
        if complete_only and not self.run_done(condition, run):
            raise SoptaError(f"{self.run_dir(condition, run)}: run is not complete")
        columns: dict[str, np.ndarray] = {}
        for name in EPISODE_FIELDS:
            values = [row[name] for row in rows]
            if name in ("ret", "wall_s"):
                columns[name] = np.array(values, dtype=np.float64)
            elif name == "reached_goal":
                columns[name] = np.array([v == "True" for v in values], dtype=bool)
            else:
                columns[name] = np.array(values, dtype=np.int64)
        return columns

    def conditions(self) -> list[str]:
        base = self.root / "conditions"
        return sorted(p.name for p in base.iterdir() if p.is_dir()) if base.is_dir() else []


class EpisodeLog:
    """Append-only CSV episode log, flushed after every row."""

    def __init__(self, path: Path) -> None:
        self._handle = path.open("w", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._handle, fieldnames=EPISODE_FIELDS)
        self._writer.writeheader()
        self._handle.flush()

    def append(self, row: dict[str, Any]) -> None:
        self._writer.writerow(row)
        self._handle.flush()

    def close(self) -> None:
        self._handle.close()

    def __enter__(self) -> EpisodeLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
