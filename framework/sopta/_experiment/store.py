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
        trajectory-*.npz         the episodes ``evaluation.keep_trajectories`` keeps, step by
                                 step (``sopta replay``)
        memory.npz               where, in odometry and view, each option ended (``sopta plan``)
        places.npz               the fitted place model of a run over places
        result.json              written last: the run's numbers, the row count of
                                 episodes.csv and the sha256 of every file of the run
    conditions/<name>/.run-<r>.<attempt>/   a run being written (never read as a result)
    summary.json                 written at the end (atomically)
    figures/*.png
    tracking/                    the trackers' own files (TensorBoard, MLflow); no result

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
    "NOT_IDENTITY",
    "DirectoryLock",
    "EpisodeLog",
    "ResultsStore",
    "config_changes",
    "file_sha256",
    "finite_json",
    "is_sealed",
    "read_json",
    "sealed",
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
            fd = self._open_lock_file()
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

    def _open_lock_file(self) -> int:
        """Open (or create) the lock file itself, never what a link in its place points to: a
        link named ``.lock`` is not sopta's, so it is removed (the link, not its target)."""
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
        for _ in range(3):
            if self.path.is_symlink():
                self.path.unlink()
                print(
                    f"sopta: removed the link {self.path} (sopta never writes through a link "
                    "inside a results directory)",
                    file=sys.stderr,
                )
            try:
                return os.open(self.path, flags, 0o644)
            except OSError as exc:
                if not self.path.is_symlink():  # a link created in between: remove it again
                    raise SoptaError(
                        f"{self.path}: cannot open the results directory's lock file "
                        f"({exc.strerror}); remove it if it is not a file"
                    ) from None
        raise SoptaError(f"{self.path}: a link keeps reappearing in place of the lock file")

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
        return self.experiment_file.is_file() and not self.experiment_file.is_symlink()

    def read_experiment(self) -> dict[str, Any]:
        """experiment.json, checked: a JSON object with every field the commands read (a
        file that parses but lacks them is as damaged as one that does not parse)."""
        if not self.is_experiment():
            raise SoptaError(f"{self.root}: not a sopta results directory (no experiment.json)")
        meta = read_json(self.experiment_file)
        problem = _experiment_problem(meta)
        if problem is not None:
            raise SoptaError(f"{self.experiment_file}: damaged: {problem}")
        return dict(meta)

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
        if os.path.lexists(self.root) and not self.root.is_dir():
            raise SoptaError(f"{self.root}: --out names a file, not a directory")
        self._refuse_nesting()
        try:
            self.lock.acquire()
        except OSError as exc:
            raise SoptaError(
                f"{self.root}: cannot create the results directory: {_why(exc)}"
            ) from None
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
            existing = self.read_experiment()
        except SoptaError as exc:
            if resume and self._stamped_by(meta["config_hash"]):
                write_json(self.experiment_file, meta)
                print(
                    f"sopta: rewrote the damaged {self.experiment_file}: every result in "
                    f"{self.root} was committed by this experiment",
                    file=sys.stderr,
                )
                self._repair()
                return True
            raise SoptaError(
                f"{exc}: experiment.json identifies the experiment, and not every result in "
                f"{self.root} says it belongs to this one; restore the file, or pass "
                "--overwrite to move these results aside, or choose another --out"
            ) from None
        if not resume:
            raise SoptaError(self._occupied_message(existing, meta))
        self.identity = _check_same_experiment(self.root, existing, meta)
        self._repair()
        # the same experiment, perhaps from a config that moved with its inputs: record where
        # its inputs are now (plan, plot and map rebuild the world from there)
        write_json(self.experiment_file, {**meta, "config_hash": self.identity})
        return True

    def _refuse_nesting(self) -> None:
        """A results directory is never inside another one: the outer one's resume would take
        the inner one's live files for leftovers, and its --overwrite would move them."""
        here = self.root.resolve()
        for parent in here.parents:
            if (parent / "experiment.json").is_file():
                raise SoptaError(
                    f"{self.root} is inside the results directory {parent}: a results "
                    "directory cannot hold another one; choose an --out outside it"
                )

    def _repair(self) -> None:
        """Before a resume writes anything: remove every link inside the directory (the
        link, never its target: sopta does not write through links) and every entry of the
        layout that has the wrong type (a run directory that is a file, a summary.json that
        is a directory), naming each; what they stood for is then redone or rewritten."""
        for path, why in self._misplaced():
            _remove(path)
            print(f"sopta: removed {path} ({why})", file=sys.stderr)
            self._verified.clear()

    def _misplaced(self) -> list[tuple[Path, str]]:
        found: list[tuple[Path, str]] = []
        for directory, dirs, files in os.walk(self.root):
            base = Path(directory)
            for name in sorted([*dirs, *files]):
                path = base / name
                if path.is_symlink():
                    found.append((path, "a link inside a results directory"))
                    continue
                expected = _expected_type(path.relative_to(self.root))
                if expected == "file" and not path.is_file():
                    found.append((path, "a directory where the results have a file"))
                elif expected == "dir" and not path.is_dir():
                    found.append((path, "a file where the results have a directory"))
            dirs[:] = [d for d in dirs if not (base / d).is_symlink() and (base / d).is_dir()]
        return found

    def _stamped_by(self, identity: str) -> bool:
        """Whether every committed result and feature report in the directory carries
        ``identity`` (so the directory provably holds that experiment)."""
        stamped = [
            *self.root.glob("conditions/*/run-*/result.json"),
            *self.root.glob("features/*/set-*.json"),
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
        here = self.root.resolve()
        if Path.cwd().resolve() == here or here in Path.cwd().resolve().parents:
            raise SoptaError(
                f"--overwrite {self.root}: cannot move aside the directory sopta is running in; "
                "run from outside it, or choose another --out"
            )
        inner = next(
            (p.parent for p in sorted(self.root.rglob("experiment.json")) if p.parent != self.root),
            None,
        )
        if inner is not None:
            raise SoptaError(
                f"--overwrite {self.root}: it holds another results directory ({inner}); move "
                "that one out first, or choose another --out"
            )
        stamp = time.strftime("%Y%m%d-%H%M%S")
        aside = here.with_name(f"{here.name}.replaced-{stamp}")
        n = 1
        while aside.exists():
            aside = here.with_name(f"{here.name}.replaced-{stamp}-{n}")
            n += 1
        old_lock = self.lock
        try:
            os.replace(self.root, aside)
        except OSError as exc:
            raise SoptaError(
                f"--overwrite {self.root}: cannot move it aside to {aside} ({_why(exc)}; a "
                "mount point or a read-only parent cannot be renamed): empty it yourself, or "
                "choose another --out"
            ) from None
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
        for name in ("features", "conditions", "figures", "tracking"):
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
        # only where this store's writers leave them: never inside a directory it does not
        # know (another results directory, a user's backup copy)
        places = [".*", "features/*/.*", "conditions/*/.*", "conditions/*/run-*/.*", "figures/.*"]
        for path in sorted({p for pattern in places for p in self.root.glob(pattern)}):
            if (path.name == _LOCK_NAME and path.parent == self.root) or path.is_symlink():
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
        _remove(directory)
        directory.mkdir(parents=True)
        return directory

    def reset_run(self, condition: str, run: int) -> Path:
        """Discard a run (committed or not) and return its fresh, empty directory."""
        directory = self.run_dir(condition, run)
        _remove(directory)
        directory.mkdir(parents=True)
        self._verified.pop((condition, run), None)
        return directory

    def discard_run(self, condition: str, run: int) -> None:
        _remove(self.run_dir(condition, run))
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
        write_json(staged / "result.json", sealed({**result, "experiment_hash": self.identity}))
        final = self.run_dir(condition, run)
        _remove(final)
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
            elif not is_sealed(result):
                problem = "result.json does not match its own sha256 (edited or damaged)"
            else:
                problem = _files_problem(directory, result) or _greedy_problem(directory, result)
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
        if not complete_only:
            rows = [r for r in rows if all(_valid_cell(k, r[k]) for k in EPISODE_FIELDS)]
        return _columns(rows, str(path))

    def conditions(self) -> list[str]:
        base = self.root / "conditions"
        return sorted(p.name for p in base.iterdir() if p.is_dir()) if base.is_dir() else []

    def read_greedy(self, condition: str, run: int) -> dict[str, Any] | None:
        """The greedy episode of a verified run (None when the run has none), its fields
        checked (their types and the lengths of its per-decision lists)."""
        problem = self.run_problem(condition, run)
        if problem is not None:
            raise SoptaError(f"{self.run_dir(condition, run)}: run is not complete: {problem}")
        path = self.run_dir(condition, run) / "greedy.json"
        if not path.is_file():
            return None
        greedy = read_json(path)
        problem = _greedy_fields_problem(greedy)
        if problem is not None:
            raise SoptaError(f"{path}: {problem}")
        return dict(greedy)


def _check_same_experiment(root: Path, existing: dict[str, Any], meta: dict[str, Any]) -> str:
    """Refuse to resume into a directory of another experiment, naming a changed input file
    or the config keys that changed; return the identity the results there carry."""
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
        changes = config_changes(existing.get("config") or {}, meta.get("config") or {})
        if not changes:
            # the same config, hashed by an older sopta (free text such as description: was
            # part of the hash then): the results there carry the recorded hash
            return str(existing["config_hash"])
        shown = "; ".join(changes[:5]) + (
            f"; and {len(changes) - 5} more" if len(changes) > 5 else ""
        )
        raise SoptaError(
            f"{root}: cannot resume: it holds experiment {existing.get('experiment')!r} made "
            f"with another config: {shown}. Undo the change to finish it, or run the new "
            "config with another --out"
        )
    return str(meta["config_hash"])


#: config keys that change no result: a resume never refuses over them (and they are not part
#: of the config hash)
NOT_IDENTITY = ("runner", "description", "tracking", "compiled")


def config_changes(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """``key: old -> new`` for every dotted key whose value differs between two resolved
    configs, leaving out the keys that change no result (NOT_IDENTITY) and, when the
    experiment's own keys explain the change, the derived ``conditions_resolved``."""
    flat_old, flat_new = _flatten(old), _flatten(new)
    changed = [
        key
        for key in sorted(set(flat_old) | set(flat_new))
        if key.split(".")[0] not in NOT_IDENTITY
        and flat_old.get(key, _ABSENT) != flat_new.get(key, _ABSENT)
    ]
    direct = [key for key in changed if not key.startswith("conditions_resolved.")]
    return [
        f"{key}: {_shown(flat_old.get(key, _ABSENT))} -> {_shown(flat_new.get(key, _ABSENT))}"
        for key in (direct or changed)
    ]


_ABSENT = object()


def _shown(value: Any) -> str:
    text = "(not set)" if value is _ABSENT else json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(data, dict) and data:
        flat: dict[str, Any] = {}
        for key, value in data.items():
            flat.update(_flatten(value, f"{prefix}{key}."))
        return flat
    return {prefix[:-1]: data}


def _why(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _remove(path: Path) -> None:
    """Remove whatever ``path`` is -- a link (never its target), a file or a directory."""
    if path.is_symlink() or path.is_file():
        path.unlink()
    elif path.is_dir():
        shutil.rmtree(path)
    elif os.path.lexists(path):  # a FIFO, a socket
        path.unlink()


def _expected_type(relative: Path) -> str | None:
    """ "file" or "dir" for the entries of the layout (module docstring), None for others."""
    parts = relative.parts
    top = parts[0]
    if len(parts) == 1:
        if top in ("experiment.json", "config.yaml", "summary.json", "progress.json"):
            return "file"
        return "dir" if top in ("features", "conditions", "figures") else None
    if top == "features":
        return "dir" if len(parts) == 2 else "file" if len(parts) == 3 else None
    if top == "figures":
        return "file" if len(parts) == 2 else None
    if top == "conditions":
        if len(parts) == 2:
            return "dir"
        if not (parts[2].startswith("run-") and parts[2][4:].isdigit()):
            return None
        return "dir" if len(parts) == 3 else "file" if len(parts) == 4 else None
    return None


#: the key under which result.json records the sha256 of its own content
_SEAL = "record_sha256"


def _content_sha256(record: dict[str, Any]) -> str:
    body = {key: value for key, value in record.items() if key != _SEAL}
    text = json.dumps(finite_json(body), sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def sealed(record: dict[str, Any]) -> dict[str, Any]:
    """``record`` with the sha256 of its own content: a record that is edited afterwards (a
    number in result.json, whose own file no other digest covers) no longer verifies."""
    return {**record, _SEAL: _content_sha256(record)}


def is_sealed(record: dict[str, Any]) -> bool:
    return record.get(_SEAL) == _content_sha256(record)


def _is_count(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _is_number(value: Any) -> bool:
    return (
        isinstance(value, (int, float)) and not isinstance(value, bool) and bool(np.isfinite(value))
    )


def _greedy_fields_problem(greedy: Any) -> str | None:
    """What is wrong with a greedy.json's fields (None: nothing)."""
    if not isinstance(greedy, dict):
        return "not a JSON object"
    if not isinstance(greedy.get("reached_goal"), bool):
        return "reached_goal is not true or false"
    for name in ("decisions", "steps", "collisions"):
        if name in greedy and not _is_count(greedy[name]):
            return f"{name} is not a count"
    if not _is_count(greedy.get("decisions")) or not _is_count(greedy.get("steps")):
        return "decisions or steps is missing"
    if not _is_number(greedy.get("ret")):
        return "ret is not a finite number"
    for name in ("trajectory", "option_starts"):  # poses (x, y[, theta])
        poses = greedy.get(name, [])
        if not isinstance(poses, list) or not all(
            isinstance(p, list) and len(p) >= 2 and all(_is_number(v) for v in p) for p in poses
        ):
            return f"{name} is not a list of poses"
    for name in ("options", "winners"):
        value = greedy.get(name)
        if value is not None and not isinstance(value, list):
            return f"{name} is not a list"
    if not all(isinstance(o, str) for o in greedy.get("options") or []):
        return "options is not a list of option names"
    if not all(_is_count(w) for w in greedy.get("winners") or []):
        return "winners is not a list of state indices"
    return None


def _greedy_problem(directory: Path, result: dict[str, Any]) -> str | None:
    """The greedy block of result.json must be the greedy.json of the run (which its sha256
    covers), field by field."""
    block = result.get("greedy")
    if block is None:
        return None
    if not isinstance(block, dict) or "greedy.json" not in result["files"]:
        return "result.json's greedy block has no greedy.json behind it"
    try:
        greedy = read_json(directory / "greedy.json")
    except SoptaError:
        return "greedy.json is corrupted"
    problem = _greedy_fields_problem(greedy)
    if problem is not None:
        return f"greedy.json: {problem}"
    for key, value in block.items():
        if greedy.get(key) != value:
            return (
                f"result.json's greedy {key} ({value!r}) is not greedy.json's ({greedy.get(key)!r})"
            )
    return None


def _experiment_problem(meta: Any) -> str | None:
    """What experiment.json lacks of what the commands read (None: nothing)."""
    if not isinstance(meta, dict):
        return "not a JSON object"
    for name in ("experiment", "config_hash"):
        if not isinstance(meta.get(name), str):
            return f"no {name!r} (a string)"
    if not isinstance(meta.get("inputs", {}), dict):
        return "'inputs' is not an object"
    config = meta.get("config")
    if not isinstance(config, dict):
        return "no 'config' (an object)"
    conditions = config.get("conditions_resolved")
    if not isinstance(conditions, dict) or not conditions:
        return "no config.conditions_resolved (an object)"
    if not all(isinstance(agent, dict) for agent in conditions.values()):
        return "a condition of config.conditions_resolved is not an object"
    for name in ("runs", "seed"):
        if not _is_count(config.get(name)):
            return f"config.{name} is not a count"
    if config["runs"] < 1:
        return "config.runs is less than 1"
    for name in ("config_file", "config_dir"):
        if meta.get(name) is not None and not isinstance(meta[name], str):
            return f"{name!r} is not a string"
    return None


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


def _columns(rows: list[dict[str, str]], where: str) -> dict[str, np.ndarray]:
    """Column arrays of an episode log; every value must be what sopta writes (a finite
    number, a count of at least 0, True or False), or the log is refused naming the file,
    row and column."""
    columns: dict[str, np.ndarray] = {}
    for name in EPISODE_FIELDS:
        values = [row[name] for row in rows]
        for line, value in enumerate(values, start=2):
            if not _valid_cell(name, value):
                raise SoptaError(
                    f"{where}: row {line}: column {name!r} holds {value!r}, not "
                    f"{_CELL_KINDS.get(name, 'a count of at least 0')}"
                )
        if name in ("ret", "wall_s"):
            columns[name] = np.array(values, dtype=np.float64)
        elif name == "reached_goal":
            columns[name] = np.array([v == "True" for v in values], dtype=bool)
        else:
            columns[name] = np.array(values, dtype=np.int64)
    return columns


_CELL_KINDS = {"ret": "a finite number", "wall_s": "a finite number", "reached_goal": "True/False"}


def _valid_cell(name: str, value: str) -> bool:
    if name == "reached_goal":
        return value in ("True", "False")
    try:
        if name in ("ret", "wall_s"):
            return bool(np.isfinite(float(value)))
        return int(value) >= 0
    except ValueError:
        return False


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
