"""``sopta.jobs``: helpers for runner plugins.

Run a job so that its failure travels back as text (:func:`run_job`, :class:`JobFailure`), and
keep worker processes to a fixed number of threads (:func:`limit_threads`,
:data:`THREAD_ENV_VARS`, :func:`available_cores`), so that every runner (local pool, Ray, a
third party's) reports failures and sizes its workers the same way.
"""

from __future__ import annotations

import os
import sys
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ._base.errors import SoptaError
from ._base.warnings import point_warnings_at_env

__all__ = ["THREAD_ENV_VARS", "JobFailure", "available_cores", "limit_threads", "run_job"]

#: environment variables that size the thread pools of BLAS/OpenMP libraries, numba and torch
THREAD_ENV_VARS = (
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "BLIS_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
    "NUMEXPR_NUM_THREADS",
    "NUMBA_NUM_THREADS",
)


@dataclass(frozen=True, slots=True)
class JobFailure:
    """A job's exception, flattened to text where it ran (exceptions may not unpickle)."""

    error: str
    traceback: str

    def as_error(self, index: int, total: int) -> SoptaError:
        """The error the runner raises for job ``index`` of ``total``, with the job's traceback."""
        return SoptaError(
            f"job {index} of {total} failed: {self.error}\n"
            f"--- traceback of job {index} ---\n{self.traceback.rstrip()}"
        )


def run_job(fn: Callable[[Any], Any], item: Any) -> Any:
    """``fn(item)``; an exception comes back as a :class:`JobFailure` with its traceback.
    Warnings point at the user's config when ``sopta run`` said which it is."""
    point_warnings_at_env()
    try:
        return fn(item)
    except Exception as exc:  # reported to the caller with its traceback
        return JobFailure(f"{type(exc).__name__}: {exc}", traceback.format_exc())


def limit_threads(threads: int) -> None:
    """Cap this process's thread pools: the variables for libraries imported from now on, and
    torch's pool if torch is already loaded (N workers must not oversubscribe the cores)."""
    for name in THREAD_ENV_VARS:
        os.environ[name] = str(threads)
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(threads)


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS reports it)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)
