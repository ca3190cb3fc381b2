"""The results store: one directory per experiment, plain files, no server.

Layout of DIR::

    .lock                        held (an OS lock) by the one process writing DIR
    experiment.json              resolved config, plugin versions, sopta version, the sha256 of
                                 every input file (maps, ...) and the hash of all of it
    config.yaml                  the resolved config, for people
    features/<hash>/set-<k>.npz  learned feature set k (shared by the conditions whose world,
                                 explorer and feature learner are identical; run r uses set r,
                                 or with ``feature_sets: K`` the set of its block of runs)
    features/<hash>/set-<k>.json exploration report, quantization error, units in use and the
                                 sha256 of the .npz, written last
    conditions/<name>/run-<r>/
        episodes.csv             one row per episode
        policy.*                 the learner's final state
        greedy.json              the greedy evaluation episode, with its trajectory
        causal_map.npz           every option executed while learning (``sopta inspect``)
        result.json              written last: the run's numbers, the row count of
                                 episodes.csv and the sha256 of every file of the run
    conditions/<name>/.run-<r>.<attempt>/   a run being written (never read as a result)
    summary.json                 written at the end (atomically)
    figures/*.png

Integrity rules:

- one writer: ``sopta run`` holds ``DIR/.lock`` (``fcntl.flock``) for the whole run; a second
  writer is refused with the holder's pid and command. The OS releases the lock when its
  holder dies, so a lock left by a killed run never blocks a resume.
- jobs write into a fresh attempt directory (or temporary feature file) of their own; only the
  lock holder commits it -- checks every file against the digests the job reported, writes
  ``result.json`` and renames the directory into place. A worker that outlives its parent can
  therefore never change a committed run, and nothing it writes is ever trusted.
- a run is complete iff its ``result.json`` verifies: every file it lists has its sha256 and
  ``episodes.csv`` has its row count. Only verified runs reach an aggregate; ``--resume``
  redoes (and names) every run or feature set that does not verify, from its seed, which
  reproduces exactly the numbers an uninterrupted run would have written.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import os
import shutil
import socket
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from .._base.errors import SoptaError
from .._base.state_io import atomic_write_bytes

__all__ = [
    "EPISODE_FIELDS",
    "DirectoryLock",
    "EpisodeLog",
    "ResultsStore",
    "file_sha256",
    "finite_json",
    "read_json",
    "write_json",
]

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

#: files of a results directory that belong to no experiment result
_LOCK_NAME = ".lock"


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
    except (OSError, ValueError, RecursionError) as exc:
        raise SoptaError(f"{path}: unreadable or corrupted JSON ({exc})") from None


def file_sha256(path: Path) -> str:
    """sha256 of a file's bytes, as hex."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# -- one writer ---------------------------------------------------------------------------------
def _lock_exclusive(fd: int) -> None:
    """Take an exclusive lock on an open file without waiting (BlockingIOError if held)."""
    try:
        import fcntl
    except ImportError:  # Windows: a byte-range lock on the first byte
        import msvcrt

        msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)  # type: ignore[attr-defined]
        return
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)


class DirectoryLock:
    """An exclusive OS lock on ``DIR/.lock`` (``fcntl.flock``), held while a run writes DIR.

    The lock belongs to the open file, so the OS drops it when its holder exits in any way
    (kill -9 included): a lock file left behind never blocks anyone. The file holds the
    holder's pid, host, start time and command, for the refusal message of the next writer.
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.path = self.root / _LOCK_NAME
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                _lock_exclusive(fd)
            except (BlockingIOError, PermissionError):
                holder = self._holder(fd)
                os.close(fd)
                raise SoptaError(
                    f"{self.root} is being written by another sopta run ({holder}); wait for "
                    "it to finish, or choose another --out"
                ) from None
            # the previous holder unlinks the file on release: make sure ours is still it
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        record = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": time.strftime("%Y-%m-%d %H:%M:%S"),
            "command": " ".join(sys.argv),
        }
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps(record).encode())
        self._fd = fd

    @staticmethod
    def _holder(fd: int) -> str:
        try:
            record = json.loads(os.pread(fd, 4096, 0).decode())
            return (
                f"pid {record['pid']} on {record['host']}, started {record['started']}: "
                f"{record['command']}"
            )
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            return "a process that is still starting"

    def release(self) -> None:
        fd, self._fd = self._fd, None
        if fd is None:
            return
        with contextlib.suppress(OSError):
            self.path.unlink()  # while still locked: nobody can take the old file after this
        os.close(fd)


# -- the directory ------------------------------------------------------------------------------
class ResultsStore:
    """Paths and integrity rules of one experiment directory."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.lock = DirectoryLock(self.root)
        #: feature sets and runs committed through this object
        self.commits = 0
        #: the config hash of the experiment this store is open for; stamped into every
        #: committed result, and a result with another stamp does not verify
        self.identity: str | None = None
        self._verified: dict[tuple[str, int], tuple[Any, str | None]] = {}

    # -- experiment-level -----------------------------------------------------------------
    @property
    def experiment_file(self) -> Path:
        return self.root / "experiment.json"

    @property
    def summary_file(self) -> Path:
        return self.root / "summary.json"

    def is_experiment(self) -> bool:
        return self.experiment_file.is_file()

    def _entries(self) -> list[Path]:
        if not self.root.is_dir():
            return []
        return [p for p in self.root.iterdir() if p.name != _LOCK_NAME]

    def open(self, meta: dict[str, Any], *, resume: bool, overwrite: bool = False) -> bool:
        """Take the directory's lock and prepare it; return True when resuming existing work.

        Refuses a directory that another process is writing; a non-empty directory without
        ``resume`` or ``overwrite`` (saying whether it holds a finished experiment, an
        unfinished one or other files, and how to go on); and on resume a directory that
        holds a different experiment, naming the input file that changed. ``overwrite``
        moves the old contents aside (never deletes them). The lock is held until
        :meth:`close`."""
        self.lock.acquire()
        try:
            return self._open_locked(meta, resume=resume, overwrite=overwrite)
        except BaseException:
            self.close()
            raise

    def _open_locked(self, meta: dict[str, Any], *, resume: bool, overwrite: bool) -> bool:
        self.identity = meta["config_hash"]
        if self._entries() and overwrite:
            self._move_aside()
        if not self._entries():
            write_json(self.experiment_file, meta)
            return False
        if not self.is_experiment():
            raise SoptaError(
                f"{self.root} is not empty and holds no experiment.json (not a sopta results "
                "directory): choose another --out, or pass --overwrite to move its contents "
                "aside"
            )
        try:
            existing = read_json(self.experiment_file)
            if not isinstance(existing, dict):
                raise SoptaError(f"{self.experiment_file}: not a JSON object")
        except SoptaError as exc:
            if resume and self._stamped_by(meta["config_hash"]):
                write_json(self.experiment_file, meta)
                print(
                    f"sopta: rewrote the damaged {self.experiment_file}: every result in "
                    f"{self.root} was committed by this experiment",
                    file=sys.stderr,
                )
                return True
            raise SoptaError(
                f"{exc}: experiment.json identifies the experiment, and not every result in "
                f"{self.root} says it belongs to this one; restore the file, or pass "
                "--overwrite to move these results aside, or choose another --out"
            ) from None
        if not resume:
            raise SoptaError(self._occupied_message(existing, meta))
        _check_same_experiment(self.root, existing, meta)
        return True

    def _stamped_by(self, identity: str) -> bool:
        """Whether every committed result and feature report in the directory carries
        ``identity`` (so the directory provably holds that experiment)."""
        stamped = [
            *self.root.glob("conditions/*/run-*/result.json"),
            *self.root.glob("features/*/run-*.json"),
        ]
        for path in stamped:
            try:
                record = read_json(path)
            except SoptaError:
                continue  # damaged: redone on resume, whatever it said
            if not isinstance(record, dict) or record.get("experiment_hash") != identity:
                return False
        return True

    def _occupied_message(self, existing: dict[str, Any], meta: dict[str, Any]) -> str:
        name = existing.get("experiment")
        same = existing.get("config_hash") == meta["config_hash"]
        if same and self.summary_file.is_file():
            what = f"the finished experiment {name!r}"
            resume = "--resume re-summarises it (and redoes anything that does not verify)"
        elif same:
            what = f"the unfinished experiment {name!r}"
            resume = "--resume finishes it"
        else:
            what = f"experiment {name!r} with another config"
            resume = "--resume is refused there"
        return (
            f"{self.root} is not empty: it holds {what}. To run again: {resume}; --out DIR "
            "writes a new directory; --overwrite moves these results aside to "
            f"{self.root.name}.replaced-<time> and starts afresh"
        )

    def _move_aside(self) -> None:
        """Rename DIR to a sibling DIR.replaced-<time> and start an empty DIR, keeping the lock
        (a process that starts in between finds DIR gone or locked, never half-moved)."""
        stamp = time.strftime("%Y%m%d-%H%M%S")
        aside = self.root.with_name(f"{self.root.name}.replaced-{stamp}")
        n = 1
        while aside.exists():
            aside = self.root.with_name(f"{self.root.name}.replaced-{stamp}-{n}")
            n += 1
        old_lock = self.lock
        os.replace(self.root, aside)
        self.lock = DirectoryLock(self.root)
        try:
            self.lock.acquire()
        finally:
            old_lock.path = aside / _LOCK_NAME
            old_lock.release()
        print(f"sopta: moved the old contents of {self.root} to {aside}", file=sys.stderr)

    def close(self) -> None:
        """Release the directory's lock."""
        self.lock.release()

    def discard_unstarted(self, created_root: bool) -> None:
        """After a failed start in a fresh directory (nothing committed yet): remove what this
        run wrote, so that the next run into the directory starts as if it were empty."""
        for name in ("experiment.json", "config.yaml", "progress.json", "summary.json"):
            (self.root / name).unlink(missing_ok=True)
        for name in ("features", "conditions", "figures"):
            shutil.rmtree(self.root / name, ignore_errors=True)
        self.clean_leftovers()
        if created_root and not self._entries():
            self.close()
            with contextlib.suppress(OSError):
                self.root.rmdir()

    def clean_leftovers(self) -> list[Path]:
        """Remove what interrupted writers leave: attempt directories, temporary feature files
        and atomic-write temporaries (``.name.*.tmp``). Only safe under the lock."""
        removed: list[Path] = []
        if not self.root.is_dir():
            return removed
        for path in sorted(self.root.rglob(".*")):
            if path.name == _LOCK_NAME and path.parent == self.root:
                continue
            if path.is_dir() and path.name.startswith(".run-"):
                shutil.rmtree(path, ignore_errors=True)
                removed.append(path)
            elif path.is_file() and (path.name.endswith(".tmp") or ".attempt-" in path.name):
                path.unlink(missing_ok=True)
                removed.append(path)
        return removed

    # -- features ---------------------------------------------------------------------------
    def feature_file(self, feature_hash: str, feature_set: int) -> Path:
        return self.root / "features" / feature_hash / f"set-{feature_set}.npz"

    def feature_report_file(self, feature_hash: str, feature_set: int) -> Path:
        return self.root / "features" / feature_hash / f"set-{feature_set}.json"

    def feature_attempt_file(self, feature_hash: str, feature_set: int, attempt: str) -> Path:
        """Where a feature job writes before the lock holder commits its file."""
        return self.root / "features" / feature_hash / f".set-{feature_set}.attempt-{attempt}.npz"

    def feature_companion_file(
        self, feature_hash: str, feature_set: int, name: str, *, attempt: str = ""
    ) -> Path:
        """A file that belongs to a feature set (a control law fitted on its exploration walk):
        ``set-<k>.<name>``, or this attempt's temporary one before the commit."""
        directory = self.root / "features" / feature_hash
        if attempt:
            return directory / f".set-{feature_set}.attempt-{attempt}.{name}"
        return directory / f"set-{feature_set}.{name}"

    def features_problem(self, feature_hash: str, feature_set: int) -> str | None:
        """Why a feature set is not usable (missing, or not what was committed)."""
        report_file = self.feature_report_file(feature_hash, feature_set)
        feature_file = self.feature_file(feature_hash, feature_set)
        if not report_file.is_file():
            return None if not feature_file.exists() else f"{report_file.name} is missing"
        try:
            report = read_json(report_file)
        except SoptaError:
            return f"{report_file.name} is corrupted"
        if not isinstance(report, dict) or not isinstance(report.get("sha256"), str):
            return f"{report_file.name} records no sha256 of the feature file"
        if self.identity is not None and report.get("experiment_hash") != self.identity:
            return f"{report_file.name} was committed by another experiment"
        if not feature_file.is_file():
            return f"{feature_file.name} is missing"
        if file_sha256(feature_file) != report["sha256"]:
            return f"{feature_file.name} does not match the sha256 recorded in {report_file.name}"
        companions = report.get("companions") or {}
        if not isinstance(companions, dict):
            return f"{report_file.name} records its companion files wrongly"
        for name, digest in companions.items():
            path = self.feature_companion_file(feature_hash, feature_set, str(name))
            if not path.is_file():
                return f"{path.name} is missing"
            if file_sha256(path) != digest:
                return f"{path.name} does not match the sha256 recorded in {report_file.name}"
        return None

    def features_done(self, feature_hash: str, feature_set: int) -> bool:
        return (
            self.feature_report_file(feature_hash, feature_set).is_file()
            and self.features_problem(feature_hash, feature_set) is None
        )

    def commit_features(
        self, feature_hash: str, feature_set: int, attempt: str, report: dict[str, Any]
    ) -> None:
        """Move a feature job's file into place and write its report (with the file's sha256,
        which must be what the job reported)."""
        staged = self.feature_attempt_file(feature_hash, feature_set, attempt)
        if not staged.is_file() or file_sha256(staged) != report.get("sha256"):
            raise SoptaError(
                f"{staged}: the file of feature set {feature_set} is missing or not what its "
                "job wrote"
            )
        companions = report.get("companions") or {}
        for name, digest in companions.items():
            staged_companion = self.feature_companion_file(
                feature_hash, feature_set, name, attempt=attempt
            )
            if not staged_companion.is_file() or file_sha256(staged_companion) != digest:
                raise SoptaError(
                    f"{staged_companion}: {name} of feature set {feature_set} is missing or not "
                    "what its job wrote"
                )
        for name in companions:
            os.replace(
                self.feature_companion_file(feature_hash, feature_set, name, attempt=attempt),
                self.feature_companion_file(feature_hash, feature_set, name),
            )
        os.replace(staged, self.feature_file(feature_hash, feature_set))
        write_json(
            self.feature_report_file(feature_hash, feature_set),
            {**report, "experiment_hash": self.identity},
        )
        self.commits += 1

    def discard_features(self, feature_hash: str, feature_set: int) -> None:
        self.feature_report_file(feature_hash, feature_set).unlink(missing_ok=True)
        self.feature_file(feature_hash, feature_set).unlink(missing_ok=True)
        directory = self.root / "features" / feature_hash
        for path in directory.glob(f"set-{feature_set}.*") if directory.is_dir() else []:
            path.unlink(missing_ok=True)

    # -- runs ---------------------------------------------------------------------------------
    def run_dir(self, condition: str, run: int) -> Path:
        return self.root / "conditions" / condition / f"run-{run}"

    def attempt_dir(self, condition: str, run: int, attempt: str) -> Path:
        """Where a task job writes before the lock holder commits the run."""
        return self.root / "conditions" / condition / f".run-{run}.{attempt}"

    def result_file(self, condition: str, run: int) -> Path:
        return self.run_dir(condition, run) / "result.json"

    def episodes_file(self, condition: str, run: int) -> Path:
        return self.run_dir(condition, run) / "episodes.csv"

    def begin_run(self, condition: str, run: int, attempt: str) -> Path:
        """A fresh attempt directory for a task job."""
        directory = self.attempt_dir(condition, run, attempt)
        if directory.exists():
            shutil.rmtree(directory)
        directory.mkdir(parents=True)
        return directory

    def reset_run(self, condition: str, run: int) -> Path:
        """Discard a run (committed or not) and return its fresh, empty directory."""
        directory = self.run_dir(condition, run)
        if directory.exists():
            shutil.rmtree(directory)
        directory.mkdir(parents=True)
        self._verified.pop((condition, run), None)
        return directory

    def discard_run(self, condition: str, run: int) -> None:
        shutil.rmtree(self.run_dir(condition, run), ignore_errors=True)
        self._verified.pop((condition, run), None)

    def commit_run(self, condition: str, run: int, attempt: str, result: dict[str, Any]) -> None:
        """Verify a task job's attempt directory against the digests the job reported, write
        its result.json and rename it into place (atomically: a run is whole or absent)."""
        staged = self.attempt_dir(condition, run, attempt)
        problem = _files_problem(staged, result)
        if problem is not None:
            raise SoptaError(
                f"{staged}: run {run} of condition {condition!r} is not what its job wrote: "
                f"{problem}"
            )
        write_json(staged / "result.json", {**result, "experiment_hash": self.identity})
        final = self.run_dir(condition, run)
        if final.exists():
            shutil.rmtree(final)
        os.replace(staged, final)
        self._verified.pop((condition, run), None)
        self.commits += 1

    def run_problem(self, condition: str, run: int) -> str | None:
        """Why a run is not complete: no result.json, or a file that does not verify."""
        directory = self.run_dir(condition, run)
        path = directory / "result.json"
        try:
            stamp: Any = tuple(
                (p.name, p.stat().st_size, p.stat().st_mtime_ns)
                for p in sorted(directory.iterdir())
            )
        except OSError:
            stamp = None
        cached = self._verified.get((condition, run))
        if stamp is not None and cached is not None and cached[0] == stamp:
            return cached[1]
        if not path.is_file():
            problem: str | None = "no result.json (the run did not finish)"
        else:
            try:
                result = read_json(path)
            except SoptaError:
                result = None
            if not isinstance(result, dict):
                problem = "result.json is corrupted"
            elif self.identity is not None and result.get("experiment_hash") != self.identity:
                problem = "result.json was committed by another experiment"
            else:
                problem = _files_problem(directory, result)
        if stamp is not None:
            self._verified[(condition, run)] = (stamp, problem)
        return problem

    def run_done(self, condition: str, run: int) -> bool:
        return self.run_problem(condition, run) is None

    def read_result(self, condition: str, run: int) -> dict[str, Any]:
        """The result.json of a verified run."""
        problem = self.run_problem(condition, run)
        if problem is not None:
            raise SoptaError(f"{self.run_dir(condition, run)}: run is not complete: {problem}")
        return dict(read_json(self.result_file(condition, run)))

    def live_episodes_file(self, condition: str, run: int) -> Path | None:
        """The episode log of the run as far as it is written: the committed one, else that
        of the newest attempt."""
        committed = self.episodes_file(condition, run)
        if committed.is_file():
            return committed
        attempts = sorted(
            (self.root / "conditions" / condition).glob(f".run-{run}.*/episodes.csv"),
            key=lambda p: p.stat().st_mtime_ns if p.exists() else 0,
        )
        return attempts[-1] if attempts else None

    def read_episodes(
        self, condition: str, run: int, *, complete_only: bool = True
    ) -> dict[str, np.ndarray]:
        """The episode log of a run as column arrays.

        With ``complete_only`` (the default) the run must verify (so every row is the one its
        job wrote) and a row that does not parse is an error; without it, the log is read as
        far as it is written (for the progress display) and a torn last row is ignored."""
        if complete_only:
            problem = self.run_problem(condition, run)
            if problem is not None:
                raise SoptaError(f"{self.run_dir(condition, run)}: run is not complete: {problem}")
            path: Path | None = self.episodes_file(condition, run)
        else:
            path = self.live_episodes_file(condition, run)
        text = path.read_text(encoding="utf-8") if path is not None and path.is_file() else ""
        rows = _parse_rows(text, strict=complete_only, where=str(path))
        return _columns(rows)

    def conditions(self) -> list[str]:
        base = self.root / "conditions"
        return sorted(p.name for p in base.iterdir() if p.is_dir()) if base.is_dir() else []


def _check_same_experiment(root: Path, existing: dict[str, Any], meta: dict[str, Any]) -> None:
    """Refuse to resume into a directory of another experiment, naming a changed input file."""
    old_inputs = existing.get("inputs") or {}
    new_inputs = meta.get("inputs") or {}
    for name in sorted(set(old_inputs) | set(new_inputs)):
        old, new = old_inputs.get(name), new_inputs.get(name)
        old_sha = old.get("sha256") if isinstance(old, dict) else None
        new_sha = new.get("sha256") if isinstance(new, dict) else None
        if old_sha != new_sha:
            if old is None or new is None:
                change = "is now named" if old is None else "is no longer named"
                field = (new or old or {}).get("field", "the config")
                detail = f"{change} by {field}"
            else:
                detail = (
                    f"(named in {new.get('field')}) changed since the experiment started "
                    f"(sha256 {str(old_sha)[:12]} -> {str(new_sha)[:12]})"
                )
            raise SoptaError(
                f"{root}: cannot resume: input file {name} {detail}; the runs already there "
                "were made from its old content. Restore the file, or choose another --out"
            )
    if existing.get("config_hash") != meta["config_hash"]:
        raise SoptaError(
            f"{root}: cannot resume: it holds experiment "
            f"{existing.get('experiment')!r} with another config (hash "
            f"{existing.get('config_hash')} != {meta['config_hash']}); "
            "choose another --out"
        )


def _files_problem(directory: Path, result: dict[str, Any]) -> str | None:
    """Check a run's files against the digests and the row count recorded for them."""
    files = result.get("files")
    rows = result.get("episodes_rows")
    if not isinstance(files, dict) or not files or not isinstance(rows, int):
        return "result.json records no checksums (written by an older sopta, or damaged)"
    for name, sha in sorted(files.items()):
        path = directory / str(name)
        if not path.is_file():
            return f"{name} is missing"
        if name == "episodes.csv":
            found = _row_count(path)
            if found != rows:
                return f"episodes.csv has {found} rows, result.json says {rows}"
        if file_sha256(path) != sha:
            return f"{name} does not match its sha256 in result.json (damaged or edited)"
    return None


def _row_count(path: Path) -> int:
    with path.open("rb") as handle:
        lines = handle.read().split(b"\n")
    return max(0, len([line for line in lines if line]) - 1)


def _parse_rows(text: str, *, strict: bool, where: str) -> list[dict[str, str]]:
    lines = text.splitlines(keepends=True)
    if not strict and lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]  # a row cut by a crash
    if not lines:
        if strict:
            raise SoptaError(f"{where}: empty episode log")
        return []
    reader = csv.DictReader(lines)
    if tuple(reader.fieldnames or ()) != EPISODE_FIELDS:
        if strict:
            raise SoptaError(f"{where}: columns {reader.fieldnames} are not {list(EPISODE_FIELDS)}")
        return []
    rows = []
    for row in reader:
        if None in row.values() or None in row or len(row) != len(EPISODE_FIELDS):
            if strict:
                raise SoptaError(f"{where}: row {reader.line_num} has the wrong number of fields")
            break
        rows.append(row)
    return rows


def _columns(rows: list[dict[str, str]]) -> dict[str, np.ndarray]:
    columns: dict[str, np.ndarray] = {}
    for name in EPISODE_FIELDS:
        values = [row[name] for row in rows]
        try:
            if name in ("ret", "wall_s"):
                columns[name] = np.array(values, dtype=np.float64)
            elif name == "reached_goal":
                columns[name] = np.array([v == "True" for v in values], dtype=bool)
            else:
                columns[name] = np.array(values, dtype=np.int64)
        except ValueError as exc:
            raise SoptaError(f"episode log column {name!r} holds a bad value ({exc})") from None
    return columns


class EpisodeLog:
    """Append-only CSV episode log, flushed after every row; counts its rows and hashes the
    exact bytes it writes, so the file can be checked against what was meant to be in it."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.rows = 0
        self._sha = hashlib.sha256()
        self._handle = path.open("w", newline="", encoding="utf-8")
        self._line = io.StringIO()
        self._writer = csv.DictWriter(self._line, fieldnames=EPISODE_FIELDS)
        self._writer.writeheader()
        self._emit()

    def _emit(self) -> None:
        text = self._line.getvalue()
        self._line.seek(0)
        self._line.truncate()
        self._handle.write(text)
        self._handle.flush()
        self._sha.update(text.encode("utf-8"))

    def append(self, row: dict[str, Any]) -> None:
        self._writer.writerow(row)
        self._emit()
        self.rows += 1

    @property
    def sha256(self) -> str:
        """sha256 of everything written so far (header and rows)."""
        return self._sha.hexdigest()

    def close(self) -> None:
        self._handle.close()

    def __enter__(self) -> EpisodeLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
