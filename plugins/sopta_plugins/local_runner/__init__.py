"""Built-in sopta plugin: the ``local`` runner, jobs on this machine's cores.

``workers: 1`` runs every job in this process, in order (no pool: breakpoints, profilers and
tracebacks work as usual). Otherwise jobs run in a :class:`concurrent.futures.ProcessPoolExecutor`
whose workers are started with ``spawn`` (or ``forkserver``), never ``fork``: forking a process
that already runs numba or torch threads can deadlock. Each worker is limited to
``threads_per_worker`` BLAS/OpenMP/numba/torch threads so that N workers do not oversubscribe N
cores. Results are handed to ``on_result`` in the calling process as each job finishes; the
first failing job stops the map: pending jobs are cancelled, running ones are terminated, and a
:class:`sopta.SoptaError` carries the job's index (and its ``label``, when the item has one)
and traceback. Ctrl-C does the same and re-raises KeyboardInterrupt.

Workers never outlive the process that started them: each arms Linux's parent-death signal
(SIGKILL) and also watches its parent's pid, so killing only the main process (kill -9, the
OOM killer) ends the workers within a fraction of a second instead of letting them run the
queued jobs. While workers are being spawned, SIGINT is blocked for the children and a
Ctrl-C in the parent is handled right after the spawn, never in its middle: a Ctrl-C then
stops the map like any other, without "Fatal Python error" or spawn tracebacks from
half-started workers.

A job's result depends only on its item (the runner passes nothing else), so serial, pool and
Ray runs of the same items give identical results.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import pickle
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Literal, TypeVar

from pydantic import Field

import sopta
import sopta.jobs
from sopta.jobs import available_cores

__all__ = ["LocalRunner", "LocalRunnerConfig", "available_cores"]

T = TypeVar("T")
R = TypeVar("R")


class LocalRunnerConfig(sopta.ComponentConfig):
    """Config of the ``local`` runner."""

    type: Literal["local"] = "local"
    workers: int | None = Field(
        default=None,
        ge=1,
        le=1024,
        description=(
            "worker processes; null = one per available core; 1 = run every job serially in "
            "this process (no pool)"
        ),
    )
    threads_per_worker: int = Field(
        default=1,
        ge=1,
        le=1024,
        description="BLAS/OpenMP/numba/torch threads in each worker process",
    )
    start_method: Literal["spawn", "forkserver"] = Field(
        default="spawn",
        description="how worker processes start (never fork: unsafe with numba/torch threads)",
    )


# -- what runs in a worker ------------------------------------------------------------------
def _init_worker(threads: int, parent_pid: int | None = None) -> None:
    """Pool initializer: the parent handles Ctrl-C; the worker dies with its parent; cap torch
    threads if torch is loaded."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # blocked while spawned
    _die_with_parent(parent_pid)
    sopta.jobs.limit_threads(threads)


_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int | None) -> None:
    """End this process as soon as the one that started it ends, however it ends.

    Linux delivers SIGKILL on the parent's death once ``prctl(PR_SET_PDEATHSIG)`` is armed;
    elsewhere (and with ``forkserver``, whose server is the parent) a daemon thread notices
    that the parent pid changed. A parent that died before either was armed is caught by
    comparing the parent pid with the one the pool was started from (``spawn``)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the watcher below still works
            pass
    parent = os.getppid()
    if parent_pid is not None and parent != parent_pid:
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(0.2)
    os._exit(1)


def _check_picklable(fn: Callable[..., Any], items: list[Any]) -> None:
    """Refuse, before any worker starts, what spawned workers could not receive."""
    try:
        pickle.dumps(fn)
    except Exception as exc:
        raise sopta.SoptaError(
            f"local runner: the job function {fn!r} cannot be sent to worker processes "
            f"({type(exc).__name__}: {exc}); use a module-level function, or workers: 1"
        ) from None
    for index, item in enumerate(items):
        try:
            pickle.dumps(item)
        except Exception as exc:
            raise sopta.SoptaError(
                f"local runner: item {index} cannot be sent to worker processes "
                f"({type(exc).__name__}: {exc})"
            ) from None


@contextlib.contextmanager
def _thread_env(threads: int) -> Iterator[None]:
    """Set the thread-count variables while workers are spawned, so that they inherit them
    before numpy or numba is first imported there; restore the parent's values afterwards."""
    saved = {name: os.environ.get(name) for name in sopta.jobs.THREAD_ENV_VARS}
    os.environ.update({name: str(threads) for name in sopta.jobs.THREAD_ENV_VARS})
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


@contextlib.contextmanager
def _spawn_shield() -> Iterator[None]:
    """While workers are spawned: children start with SIGINT blocked (a Ctrl-C sent to the
    process group cannot interrupt their interpreter start-up or the unpickling of their
    instructions), and the parent's own SIGINT/SIGTERM handlers run after the spawn, not in
    the middle of writing a child's instructions."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[signal.Signals] = []

    def defer(signum: int, frame: object) -> None:
        received.append(signal.Signals(signum))

    deferred = [
        signal.SIGINT,
        signal.SIGTERM,
        *([signal.SIGHUP] if hasattr(signal, "SIGHUP") else []),
    ]
    handlers = {sig: signal.signal(sig, defer) for sig in deferred}
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a pending Ctrl-C arrives: deferred
        for sig, handler in handlers.items():
            signal.signal(sig, handler)
        if received:
            handler = handlers[received[0]]
            if callable(handler):
                handler(received[0], None)
            elif handler != signal.SIG_IGN:
                raise KeyboardInterrupt


def _label(item: Any) -> str:
    label = getattr(item, "label", None)
    return f" ({label})" if isinstance(label, str) else ""


_WORKER_DIED = (
    "a worker process died unexpectedly (killed, out of memory, or crashed in native code); "
    "no traceback is available. If the jobs are started from a script, its top-level code "
    "must be under 'if __name__ == \"__main__\":' (spawned workers import the script)"
)


# -- the runner -----------------------------------------------------------------------------
class LocalRunner(sopta.Runner):
    """Runs jobs serially (one worker) or in a pool of spawned worker processes.

    The pool is started by the first :meth:`map` that needs it and kept for later calls until
    :meth:`close` (also a context manager). After a failure or an interrupt the pool is torn
    down and a later :meth:`map` starts a fresh one.
    """

    def __init__(
        self,
        workers: int | None = None,
        *,
        threads_per_worker: int = 1,
        start_method: Literal["spawn", "forkserver"] = "spawn",
    ) -> None:
        if workers is not None and workers < 1:
            raise sopta.SoptaError(f"local runner: workers must be >= 1 or None, got {workers}")
        self.workers = workers if workers is not None else available_cores()
        self.threads_per_worker = threads_per_worker
        self.start_method = start_method
        self._pool: ProcessPoolExecutor | None = None
        self._pool_size = 0

    def __enter__(self) -> LocalRunner:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def map(
        self,
        fn: Callable[[T], R],
        items: Sequence[T],
        on_result: Callable[[int, R], None],
    ) -> None:
        items = list(items)
        if not items:
            return
        if self.workers == 1:
            self._map_serial(fn, items, on_result)
        else:
            self._map_pool(fn, items, on_result)

    def _map_serial(
        self, fn: Callable[[T], R], items: list[T], on_result: Callable[[int, R], None]
    ) -> None:
        total = len(items)
        for index, item in enumerate(items):
            try:
                result = fn(item)
            except Exception as exc:
                failure = sopta.jobs.JobFailure(
                    f"{type(exc).__name__}: {exc}", traceback.format_exc()
                )
                raise failure.as_error(index, total) from exc
            on_result(index, result)

    def _ensure_pool(self, size: int) -> ProcessPoolExecutor:
        if self._pool is not None and self._pool_size >= size:
            return self._pool
        self._terminate_pool()
        context = multiprocessing.get_context(self.start_method)
        parent = os.getpid() if self.start_method == "spawn" else None
        self._pool = ProcessPoolExecutor(
            max_workers=size,
            mp_context=context,
            initializer=_init_worker,
            initargs=(self.threads_per_worker, parent),
        )
        self._pool_size = size
        return self._pool

    def _map_pool(
        self, fn: Callable[[T], R], items: list[T], on_result: Callable[[int, R], None]
    ) -> None:
        total = len(items)
        _check_picklable(fn, items)
        pool = self._ensure_pool(min(self.workers, total))
        futures: dict[Future[Any], int] = {}
        try:
            # workers are spawned on demand by submit: they inherit the thread limits
            with _thread_env(self.threads_per_worker), _spawn_shield():
                for index, item in enumerate(items):
                    try:
                        futures[pool.submit(sopta.jobs.run_job, fn, item)] = index
                    except (BrokenProcessPool, OSError) as exc:
                        # a job already submitted killed its worker; on Python 3.11 submit can
                        # also fail with OSError then: the pool's manager thread marks the pool
                        # broken and closes its wakeup pipe without the lock submit holds
                        if isinstance(exc, OSError) and not getattr(pool, "_broken", False):
                            raise
                        break
            if not futures:
                raise sopta.SoptaError(f"while submitting jobs: {_WORKER_DIED}")
            # the jobs submitted before the pool broke fail with it: the wait below names them
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in sorted(done, key=futures.__getitem__):  # stable order per batch
                    index = futures[future]
                    result = self._result_of(future, index, total, _label(items[index]))
                    on_result(index, result)
        except BaseException:
            # the first error (a job's, on_result's or Ctrl-C) stops everything: terminate what
            # runs rather than waiting for long jobs to finish (queued jobs fail with the pool)
            self._terminate_pool()
            raise

    @staticmethod
    def _result_of(future: Future[Any], index: int, total: int, label: str = "") -> Any:
        try:
            result = future.result()
        except BrokenProcessPool:
            raise sopta.SoptaError(f"job {index} of {total}{label}: {_WORKER_DIED}") from None
        except Exception as exc:  # e.g. the job's result could not be pickled
            raise sopta.SoptaError(
                f"job {index} of {total}{label} ran but its result could not be returned: "
                f"{type(exc).__name__}: {exc}"
            ) from exc
        if isinstance(result, sopta.jobs.JobFailure):
            raise result.as_error(index, total)
        return result

    def _terminate_pool(self) -> None:
        pool, self._pool, self._pool_size = self._pool, None, 0
        if pool is None:
            return
        # ProcessPoolExecutor has no public way to stop running jobs before Python 3.14
        # (terminate_workers); terminate the worker processes, then let it clean up.
        terminate = getattr(pool, "terminate_workers", None)
        if callable(terminate):
            terminate()
        else:
            processes = dict(getattr(pool, "_processes", None) or {})
            for process in processes.values():
                if process.is_alive():
                    # SIGKILL, not SIGTERM: a stopped worker (SIGSTOP, a debugger) acts on
                    # SIGTERM only once continued, and the shutdown must not wait for that;
                    # a worker writes only its own attempt files, so nothing is lost
                    process.kill()
            # Let the executor's manager thread fail the pending futures before anything is
            # cancelled: on Python 3.11 it raises InvalidStateError on a cancelled future.
            manager = getattr(pool, "_executor_manager_thread", None)
            if manager is not None:
                manager.join(timeout=30)
        pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        """Shut the worker pool down (waits for nothing: no job is running between maps)."""
        pool, self._pool, self._pool_size = self._pool, None, 0
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _build(config: LocalRunnerConfig, ctx: sopta.BuildContext) -> LocalRunner:
    return LocalRunner(
        config.workers,
        threads_per_worker=config.threads_per_worker,
        start_method=config.start_method,
    )


@sopta.hookimpl
def sopta_runners() -> list[sopta.ComponentSpec]:
    return [
        sopta.ComponentSpec(
            name="local",
            factory=_build,
            config_model=LocalRunnerConfig,
            description="runs on this machine: serially (workers: 1) or a pool of processes",
        )
    ]
