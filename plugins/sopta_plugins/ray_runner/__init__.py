"""Built-in sopta plugin: the ``ray`` runner, jobs as Ray tasks on one machine or a cluster.

Ray is imported only when the runner is built or used, so this module (and ``sopta plugins``)
works without Ray installed. With ``address: null`` the runner starts a private local Ray on
the first :meth:`RayRunner.map` and shuts it down in :meth:`RayRunner.close`; with ``"auto"``
or ``"ray://host:10001"`` it joins an existing cluster (and leaves it running). If Ray is
already initialised in this process (a notebook, a test fixture), that Ray is used and left
alone.

Each item becomes one task reserving ``num_cpus`` CPUs; results reach ``on_result`` in the
calling process as tasks finish (``ray.wait``). The first failing job stops the map: the other
tasks are cancelled (``ray.cancel(force=True)``) and a :class:`sopta.SoptaError` carries the
job's index (and its ``label``, when the item has one) and traceback. Ctrl-C does the same and
re-raises KeyboardInterrupt.

A local Ray started here is fate-shared with this process (for what ``ray.init`` starts, Ray
arms the parent-death signal, or runs a reaper process where it cannot), so its workers end
when this process is killed; and nothing a Ray worker writes is trusted before the caller has
checked and committed it.

On a cluster, ``fn`` must be importable on every node (sopta and the plugins installed there)
and anything a job writes (the results directory) must be on a filesystem all nodes share.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from typing import Any, Literal, TypeVar

from pydantic import Field

import sopta
import sopta.jobs

__all__ = ["RayRunner", "RayRunnerConfig"]

T = TypeVar("T")
R = TypeVar("R")


class RayRunnerConfig(sopta.ComponentConfig):
    """Config of the ``ray`` runner."""

    type: Literal["ray"] = "ray"
    address: str | None = Field(
        default=None,
        description=(
            'Ray cluster to join: "auto" (the cluster this node belongs to) or '
            '"ray://HOST:PORT" (Ray client); null = start a local Ray for this experiment'
        ),
    )
    num_cpus: float = Field(default=1.0, gt=0, description="CPUs reserved by each job (task)")
    local_num_cpus: int | None = Field(
        default=None,
        ge=1,
        description="CPUs of the local Ray started when address is null; null = all cores",
    )
    max_retries: int = Field(
        default=3,
        ge=0,
        description=(
            "times Ray reruns a job whose worker or node died (not jobs that raised an error)"
        ),
    )
    init_kwargs: dict[str, Any] = Field(
        default_factory=dict,
        description="extra keyword arguments for ray.init (runtime_env, namespace, ...)",
    )


_ANSI_ESCAPE = re.compile(r"\x1b\[[0-9;]*m")


# -- what runs in a task --------------------------------------------------------------------
def _call_job(fn: Callable[[Any], Any], item: Any, threads: int) -> Any:
    """Run one job in a Ray worker; an exception comes back as a :class:`sopta.jobs.JobFailure`."""
    sopta.jobs.limit_threads(threads)
    return sopta.jobs.run_job(fn, item)


def _require_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise sopta.SoptaError(
            f"the ray runner needs Ray, which cannot be imported ({exc}): pip install 'sopta[ray]'"
        ) from None
    return ray


def _plain(text: str) -> str:
    """Ray's error text without its terminal colour codes."""
    return _ANSI_ESCAPE.sub("", text)


# -- the runner -----------------------------------------------------------------------------
class RayRunner(sopta.Runner):
    """Runs every job as a Ray task; see the module docstring."""

    def __init__(
        self,
        address: str | None = None,
        *,
        num_cpus: float = 1.0,
        local_num_cpus: int | None = None,
        max_retries: int = 3,
        init_kwargs: dict[str, Any] | None = None,
    ) -> None:
        self._ray = _require_ray()
        if num_cpus <= 0:
            raise sopta.SoptaError(f"ray runner: num_cpus must be > 0, got {num_cpus}")
        self.address = address
        self.num_cpus = num_cpus
        self.local_num_cpus = local_num_cpus
        self.max_retries = max_retries
        self.init_kwargs = dict(init_kwargs or {})
        #: True when this runner called ray.init (and so must call ray.shutdown)
        self.started_ray = False
        self._remote: Any = None

    def __enter__(self) -> RayRunner:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    @property
    def threads_per_job(self) -> int:
        return max(1, int(self.num_cpus))

    def _connect(self) -> None:
        ray = self._ray
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False}
            if self.address is None:
                kwargs["num_cpus"] = self.local_num_cpus or sopta.jobs.available_cores()
            else:
                kwargs["address"] = self.address
            kwargs.update(self.init_kwargs)
            # thread limits for every worker of this job, before numpy or numba loads there
            runtime_env = dict(kwargs.get("runtime_env") or {})
            env_vars = {name: str(self.threads_per_job) for name in sopta.jobs.THREAD_ENV_VARS}
            env_vars.update(runtime_env.get("env_vars") or {})
            runtime_env["env_vars"] = env_vars
            kwargs["runtime_env"] = runtime_env
            where = "a local Ray" if self.address is None else f"Ray at {self.address!r}"
            try:
                ray.init(**kwargs)
            except Exception as exc:
                raise sopta.SoptaError(
                    f"ray runner: could not start or join {where}: {type(exc).__name__}: {exc}"
                ) from exc
            self.started_ray = True
        if self._remote is None:
            self._remote = ray.remote(_call_job).options(
                num_cpus=self.num_cpus, max_retries=self.max_retries
            )

    def map(
        self,
        fn: Callable[[T], R],
        items: Sequence[T],
        on_result: Callable[[int, R], None],
    ) -> None:
        items = list(items)
        if not items:
            return
        self._connect()
        ray = self._ray
        total = len(items)
        fn_ref = ray.put(fn)  # shipped once, not once per task
        refs = [self._remote.remote(fn_ref, item, self.threads_per_job) for item in items]
        index_of = {ref: index for index, ref in enumerate(refs)}
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    index = index_of[ref]
                    label = getattr(items[index], "label", None)
                    on_result(index, self._result_of(ref, index, total, label))
        except BaseException:
            for ref in pending:  # the first error stops every other job
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # already finished or gone
                    pass
            raise

    def _result_of(self, ref: Any, index: int, total: int, label: str | None = None) -> Any:
        ray = self._ray
        job = f"job {index} of {total}" + (f" ({label})" if isinstance(label, str) else "")
        try:
            result = ray.get(ref)
        except ray.exceptions.RayTaskError as exc:  # failed outside fn, e.g. unpickling the item
            raise sopta.SoptaError(
                f"{job} failed in Ray before or after running the job (the job's "
                "function and items must be importable on every Ray worker: installed, in the "
                f"working directory, or shipped with init_kwargs.runtime_env): {_plain(str(exc))}"
            ) from None
        except ray.exceptions.RayError as exc:  # worker or node died, out of memory, ...
            raise sopta.SoptaError(
                f"{job}: Ray could not run it ({type(exc).__name__}): {_plain(str(exc))}"
            ) from None
        if isinstance(result, sopta.jobs.JobFailure):
            raise result.as_error(index, total)
        return result

    def close(self) -> None:
        """Disconnect from Ray if this runner connected: a local Ray it started stops, a
        joined cluster keeps running; a Ray initialised by someone else is left alone."""
        self._remote = None
        if self.started_ray and self._ray.is_initialized():
            self._ray.shutdown()
        self.started_ray = False


def _build(config: RayRunnerConfig, ctx: sopta.BuildContext) -> RayRunner:
    return RayRunner(
        config.address,
        num_cpus=config.num_cpus,
        local_num_cpus=config.local_num_cpus,
        max_retries=config.max_retries,
        init_kwargs=config.init_kwargs,
    )


@sopta.hookimpl
def sopta_runners() -> list[sopta.ComponentSpec]:
    return [
        sopta.ComponentSpec(
            name="ray",
            factory=_build,
            config_model=RayRunnerConfig,
            description="runs as Ray tasks: a local Ray, or a cluster (address: auto/ray://...)",
        )
    ]
