"""``check_runner``: the contract of :class:`sopta.Runner`.

The jobs are module-level functions of this module, so that runners that send them to other
processes or machines (spawned workers, Ray tasks) can import them there.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import numpy as np

from ..._base.errors import SoptaError
from ..._runtime.interfaces import BuildContext, Runner
from ._core import Maker, expect, expect_built

__all__ = ["runner_checks"]

FAILING_ITEM = 3


def square_job(item: int) -> int:
    return item * item


def seeded_job(item: int) -> list[float]:
    """A numpy-seeded job: its result depends on its item alone."""
    return np.random.default_rng([item, 7]).normal(size=4).tolist()


def failing_job(item: int) -> int:
    if item == FAILING_ITEM:
        raise ValueError(f"job {item} failed on purpose")
    return item


class _RunnerChecks:
    def __init__(self, make: Maker, *, seed: int, items: int) -> None:
        self.make = make
        self.seed = seed
        self.items = items
        self._runner: Runner | None = None

    def runner(self) -> Runner:
        """One runner for every check (starting workers or a cluster is what costs)."""
        if self._runner is None:
            runner = self.make(BuildContext(seed=self.seed))
            expect_built(runner, Runner)
            self._runner = runner
        return self._runner

    def collect(self, fn: Callable[[Any], Any], items: list[Any]) -> list[tuple[int, Any, int]]:
        got: list[tuple[int, Any, int]] = []
        self.runner().map(fn, items, lambda i, r: got.append((i, r, os.getpid())))
        return got

    # -- checks -------------------------------------------------------------------------------
    def delivers_every_result_once(self) -> None:
        items = list(range(self.items))
        got = self.collect(square_job, items)
        indices = sorted(i for i, _, _ in got)
        expect(
            indices == items,
            f"Runner.map called on_result for indices {indices}, expected each of "
            f"0..{len(items) - 1} once",
        )
        wrong = [(i, r) for i, r, _ in got if r != i * i]
        expect(not wrong, f"on_result(index, result) got results of other items: {wrong[:3]}")
        here = os.getpid()
        expect(
            all(pid == here for _, _, pid in got),
            "on_result was called in another process (it must run in the calling process)",
        )

    def gives_the_serial_results(self) -> None:
        items = list(range(self.items))
        got = {i: r for i, r, _ in self.collect(seeded_job, items)}
        serial = {i: seeded_job(i) for i in items}
        expect(
            got == serial,
            "Runner.map gave other results than calling the job here, in order (a job's result "
            "depends on its item alone)",
        )

    def empty_items(self) -> None:
        got = self.collect(square_job, [])
        expect(got == [], f"Runner.map over no items called on_result {len(got)} times")

    def reports_the_failing_job(self) -> None:
        items = list(range(self.items))
        try:
            self.collect(failing_job, items)
        except SoptaError as exc:
            message = str(exc)
            expect(
                f"job {FAILING_ITEM}" in message and "failed on purpose" in message,
                "the SoptaError of a failing job must name the job's index and its error; got "
                f"{message.splitlines()[0]!r}",
            )
            expect(
                "failing_job" in message,
                "the SoptaError of a failing job must carry the job's traceback (where it failed)",
            )
        except Exception as exc:
            raise AssertionError(
                f"a failing job surfaced as {type(exc).__name__}: {exc} (expected a "
                "sopta.SoptaError naming the job)"
            ) from None
        else:
            raise AssertionError("Runner.map returned normally although a job raised")

    def can_map_again_after_a_failure(self) -> None:
        try:
            self.collect(failing_job, list(range(self.items)))
        except SoptaError:
            pass
        got = self.collect(square_job, [1, 2])
        expect(
            sorted(r for _, r, _ in got) == [1, 4],
            "Runner.map after a failed map did not run the new jobs",
        )

    def close_twice(self) -> None:
        runner = self.runner()
        runner.close()
        runner.close()
        self._runner = None

    def close(self) -> None:
        """Close the shared runner if a check left it open (a check run as a test of its own
        ends here, so that no worker pool outlives its test)."""
        runner, self._runner = self._runner, None
        if runner is not None:
            runner.close()


def runner_checks(
    make: Maker, *, seed: int, items: int
) -> tuple[list[tuple[str, Callable[[], None]]], Callable[[], None]]:
    """The checks, and the cleanup that closes the runner they share."""
    c = _RunnerChecks(make, seed=seed, items=items)
    return [
        ("check_runner_delivers_every_result_once", c.delivers_every_result_once),
        ("check_runner_gives_the_serial_results", c.gives_the_serial_results),
        ("check_runner_empty_items", c.empty_items),
        ("check_runner_reports_the_failing_job", c.reports_the_failing_job),
        ("check_runner_can_map_again_after_a_failure", c.can_map_again_after_a_failure),
        ("check_runner_close_twice", c.close_twice),
    ], c.close
