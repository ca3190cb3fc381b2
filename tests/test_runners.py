"""The local and ray runners: same results serially, in a process pool and on Ray; errors and
interrupts stop the map cleanly with a clear message.

Job functions live at module level so that spawned workers and Ray workers can import them.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

import sopta
from sopta_plugins.local_runner import LocalRunner, LocalRunnerConfig, available_cores
from sopta_plugins.ray_runner import RayRunner, RayRunnerConfig

TESTS_DIR = Path(__file__).resolve().parent


# -- jobs (module level: importable by spawned and Ray workers) -------------------------------
def seeded_job(seed: int) -> tuple[np.ndarray, float]:
    """A small numpy-seeded computation whose result depends only on the seed."""
    rng = np.random.default_rng(seed)
    walk = np.cumsum(rng.normal(size=200))
    return walk[::20].copy(), float(np.tanh(walk).sum())


def pid_job(item: int) -> tuple[int, int]:
    return item, os.getpid()


def env_job(item: int) -> dict[str, str | None]:
    names = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")
    return {name: os.environ.get(name) for name in names}


def failing_job(item: int) -> int:
    if item == 3:
        raise ValueError(f"bad item {item}")
    return item


def fail_first_then_slow_job(args: tuple[int, str]) -> int:
    """Job 0 fails at once; every other job records that it started, then takes a while."""
    item, marker_dir = args
    if item == 0:
        raise RuntimeError("first job fails")
    Path(marker_dir, f"started-{item}").touch()
    time.sleep(1.0)
    return item


def dying_job(item: int) -> int:
    if item == 1:
        os._exit(3)  # the worker process vanishes without a Python exception
    return item


def unpicklable_result_job(item: int) -> object:
    return lambda: item


def slow_job(item: int) -> int:
    time.sleep(0.5)
    return item


def collect(runner: sopta.Runner, fn, items) -> dict[int, object]:
    results: dict[int, object] = {}

    def on_result(index: int, result: object) -> None:
        assert index not in results, f"on_result called twice for job {index}"
        results[index] = result

    runner.map(fn, items, on_result)
    return results


def assert_same_results(a: dict[int, object], b: dict[int, object]) -> None:
    assert sorted(a) == sorted(b)
    for index in a:
        walk_a, total_a = a[index]  # type: ignore[misc]
        walk_b, total_b = b[index]  # type: ignore[misc]
        np.testing.assert_array_equal(walk_a, walk_b)
        assert total_a == total_b


SEEDS = [11, 22, 33, 44, 55]


@pytest.fixture(scope="module")
def serial_results() -> dict[int, object]:
    return collect(LocalRunner(workers=1), seeded_job, SEEDS)


@pytest.fixture(scope="module")
def pool() -> Iterator[LocalRunner]:
    runner = LocalRunner(workers=2)
    yield runner
    runner.close()


# -- registry and config ----------------------------------------------------------------------
def test_runners_are_registered_and_built_from_config() -> None:
    registry = sopta.get_registry()
    runners = registry.components("runner")
    assert {"local", "ray"} <= set(runners)
    local = registry.build("runner", LocalRunnerConfig(workers=1))
    assert isinstance(local, LocalRunner) and local.workers == 1
    assert LocalRunner().workers == available_cores()


def test_configs_refuse_bad_values() -> None:
    with pytest.raises(ValidationError, match="workers"):
        LocalRunnerConfig(workers=0)
    with pytest.raises(ValidationError, match="start_method"):
        LocalRunnerConfig(start_method="fork")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="num_cpus"):
        RayRunnerConfig(num_cpus=0)
    with pytest.raises(ValidationError, match="max_retries"):
        RayRunnerConfig(max_retries=-1)
    with pytest.raises(ValidationError, match="adress"):
        RayRunnerConfig.model_validate({"type": "ray", "adress": "auto"})


# -- serial -----------------------------------------------------------------------------------
def test_serial_runs_in_this_process_in_order() -> None:
    order: list[int] = []
    results: dict[int, tuple[int, int]] = {}

    def on_result(index: int, result: tuple[int, int]) -> None:
        order.append(index)
        results[index] = result

    LocalRunner(workers=1).map(pid_job, [5, 6, 7], on_result)
    assert order == [0, 1, 2]
    assert results == {i: (5 + i, os.getpid()) for i in range(3)}


def test_serial_error_names_the_job_and_keeps_its_traceback() -> None:
    seen: list[int] = []
    with pytest.raises(sopta.SoptaError) as info:
        LocalRunner(workers=1).map(failing_job, list(range(6)), lambda i, r: seen.append(i))
    message = str(info.value)
    assert "job 3 of 6 failed: ValueError: bad item 3" in message
    assert "Traceback" in message and "failing_job" in message
    assert isinstance(info.value.__cause__, ValueError)
    assert seen == [0, 1, 2]  # nothing after the failure ran


def test_empty_items_call_nothing() -> None:
    calls: list[int] = []
    LocalRunner(workers=2).map(seeded_job, [], lambda i, r: calls.append(i))
    assert calls == []


# -- process pool -----------------------------------------------------------------------------
def test_pool_gives_the_serial_results_from_other_processes(
    pool: LocalRunner, serial_results: dict[int, object]
) -> None:
    assert_same_results(collect(pool, seeded_job, SEEDS), serial_results)
    pids = collect(pool, pid_job, list(range(4)))
    assert {item for item, _ in pids.values()} == {0, 1, 2, 3}  # type: ignore[misc]
    assert os.getpid() not in {pid for _, pid in pids.values()}  # type: ignore[misc]


def test_pool_workers_run_one_thread_each(pool: LocalRunner) -> None:
    parent_before = dict(os.environ)
    envs = collect(pool, env_job, [0, 1])
    for env in envs.values():
        assert set(env.values()) == {"1"}  # type: ignore[union-attr]
    assert dict(os.environ) == parent_before  # the parent's environment is restored


def test_pool_error_names_the_job_and_carries_the_worker_traceback(pool: LocalRunner) -> None:
    with pytest.raises(sopta.SoptaError) as info:
        collect(pool, failing_job, list(range(6)))
    message = str(info.value)
    assert "job 3 of 6 failed: ValueError: bad item 3" in message
    assert "Traceback" in message and "failing_job" in message
    # the pool was torn down and the next map starts a fresh one
    assert_same_results(
        collect(pool, seeded_job, SEEDS[:2]), collect(LocalRunner(1), seeded_job, SEEDS[:2])
    )


def test_pool_error_cancels_pending_jobs(tmp_path: Path) -> None:
    items = [(i, str(tmp_path)) for i in range(10)]
    with LocalRunner(workers=2) as runner:
        with pytest.raises(sopta.SoptaError, match="job 0 of 10 failed: RuntimeError"):
            collect(runner, fail_first_then_slow_job, items)
        assert runner._pool is None
    started = list(tmp_path.glob("started-*"))
    # without cancellation all 9 other jobs would run; a few may have started already
    assert len(started) < 9, started


def test_pool_reports_a_dead_worker(pool: LocalRunner) -> None:
    with pytest.raises(sopta.SoptaError, match="worker process died unexpectedly"):
        collect(pool, dying_job, [0, 1, 2])


def test_a_worker_dying_while_jobs_are_submitted_is_reported_as_such(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Python 3.11's pool can fail a submit with OSError('handle is closed') when its manager
    thread found a dead worker a moment before (it marks the pool broken and closes the pipe
    that submit writes to, without submit's lock): that is a dead worker, not an internal
    error. The race is reproduced by making submit fail the way it does in it."""
    from concurrent.futures import ProcessPoolExecutor

    real_submit = ProcessPoolExecutor.submit
    calls = []

    def racing_submit(self, fn, /, *args, **kwargs):  # type: ignore[no-untyped-def]
        calls.append(1)
        if len(calls) == 2:  # job 0's worker has died (below) and the pool is broken
            deadline = time.monotonic() + 30.0
            while not self._broken and time.monotonic() < deadline:
                time.sleep(0.01)
            raise OSError("handle is closed")
        return real_submit(self, fn, *args, **kwargs)

    monkeypatch.setattr(ProcessPoolExecutor, "submit", racing_submit)
    with LocalRunner(workers=2) as runner:
        # job 0 (item 1: its worker dies) was submitted before the pool broke: it is named,
        # as when no submit races
        with pytest.raises(sopta.SoptaError, match=r"job 0 of 3.*: a worker process died"):
            collect(runner, dying_job, [1, 0, 2])
        assert runner._pool is None


def test_an_oserror_of_a_healthy_pool_is_not_called_a_dead_worker(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from concurrent.futures import ProcessPoolExecutor

    def failing_submit(self, fn, /, *args, **kwargs):  # type: ignore[no-untyped-def]
        raise OSError("no space left on device")

    monkeypatch.setattr(ProcessPoolExecutor, "submit", failing_submit)
    with LocalRunner(workers=2) as runner:
        with pytest.raises(OSError, match="no space left"):
            collect(runner, pid_job, [0, 1])


def test_pool_refuses_what_cannot_be_pickled(pool: LocalRunner) -> None:
    with pytest.raises(sopta.SoptaError, match="use a module-level function"):
        collect(pool, lambda item: item, [0, 1])
    with pytest.raises(sopta.SoptaError, match="item 1 cannot be sent"):
        collect(pool, pid_job, [0, lambda: 1])


def test_pool_reports_a_result_that_cannot_be_pickled(pool: LocalRunner) -> None:
    with pytest.raises(sopta.SoptaError, match="job 0 of 1 ran but its result could not be"):
        collect(pool, unpicklable_result_job, [0])


def test_keyboard_interrupt_shuts_the_pool_down() -> None:
    runner = LocalRunner(workers=2)

    def interrupt(index: int, result: object) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        runner.map(slow_job, list(range(6)), interrupt)
    assert runner._pool is None
    # the runner still works afterwards, with a new pool
    assert collect(runner, slow_job, [1, 2]) == {0: 1, 1: 2}
    processes = list(runner._pool._processes.values())  # type: ignore[union-attr]
    runner.close()
    for process in processes:
        process.join(timeout=10)
        assert not process.is_alive()


INTERRUPTED_SCRIPT = """
import sys
sys.path.insert(0, {tests_dir!r})
from sopta_plugins.local_runner import LocalRunner
from test_runners import slow_job

def on_result(index, result):
    pids = [p.pid for p in runner._pool._processes.values()]
    print("running", *pids, flush=True)
    sys.stdin.readline()  # wait until the test has sent SIGINT

if __name__ == "__main__":
    runner = LocalRunner(workers=2)
    runner.map(slow_job, list(range(20)), on_result)
"""


def test_ctrl_c_stops_the_workers_without_noise(tmp_path: Path) -> None:
    """SIGINT to the whole process group, as a terminal's Ctrl-C: the parent raises
    KeyboardInterrupt, the workers stay quiet and are gone when it exits."""
    script = tmp_path / "interrupted.py"
    script.write_text(INTERRUPTED_SCRIPT.format(tests_dir=str(TESTS_DIR)))
    process = subprocess.Popen(
        [sys.executable, str(script)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, like a terminal's foreground job
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        assert line.startswith("running"), line
        worker_pids = [int(pid) for pid in line.split()[1:]]
        os.killpg(process.pid, signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode != 0
    assert stderr.count("Traceback (most recent call last)") == 1, stderr
    assert stderr.rstrip().endswith("KeyboardInterrupt"), stderr
    for pid in worker_pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


# -- ray --------------------------------------------------------------------------------------
def test_ray_plugin_imports_without_ray() -> None:
    code = (
        "import sys\n"
        "import sopta_plugins.ray_runner as plugin\n"
        "import sopta\n"
        "assert 'ray' in sopta.get_registry().components('runner')\n"
        "assert 'ray' not in sys.modules, 'ray was imported'\n"
        "sys.modules['ray'] = None  # as if Ray were not installed\n"
        "try:\n"
        "    plugin.RayRunner()\n"
        "except sopta.SoptaError as exc:\n"
        "    assert 'pip install' in str(exc), exc\n"
        "else:\n"
        "    raise AssertionError('no error without ray')\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


@pytest.fixture(scope="module")
def ray_runner() -> Iterator[RayRunner]:
    ray = pytest.importorskip("ray")
    if ray.is_initialized():
        pytest.skip("Ray is already initialised in this process")
    # the job functions live in this test module: make it importable by the Ray workers
    pythonpath = os.pathsep.join([str(TESTS_DIR), str(TESTS_DIR.parent)])
    runner = sopta.get_registry().build(
        "runner",
        RayRunnerConfig(
            local_num_cpus=2,
            init_kwargs={
                "runtime_env": {"env_vars": {"PYTHONPATH": pythonpath}},
                "log_to_driver": False,
            },
        ),
    )
    assert isinstance(runner, RayRunner)
    yield runner
    runner.close()
    assert not ray.is_initialized(), "the runner did not shut down the local Ray it started"


def test_ray_gives_the_serial_results(
    ray_runner: RayRunner, serial_results: dict[int, object]
) -> None:
    assert_same_results(collect(ray_runner, seeded_job, SEEDS), serial_results)
    assert ray_runner.started_ray
    envs = collect(ray_runner, env_job, [0])
    assert set(envs[0].values()) == {"1"}  # type: ignore[union-attr]


def test_ray_error_names_the_job_and_carries_its_traceback(ray_runner: RayRunner) -> None:
    with pytest.raises(sopta.SoptaError) as info:
        collect(ray_runner, failing_job, list(range(6)))
    message = str(info.value)
    assert "job 3 of 6 failed: ValueError: bad item 3" in message
    assert "Traceback" in message and "failing_job" in message
    # the runner keeps working after a failure
    assert collect(ray_runner, failing_job, [0, 1]) == {0: 0, 1: 1}
