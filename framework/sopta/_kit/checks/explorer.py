"""``check_explorer``: the contract of :class:`sopta.Explorer`."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..._runtime.interfaces import BuildContext, ExplorationReport, Explorer, World
from ._core import Maker, expect, expect_built
from .recording import RecordingFeatureLearner

__all__ = ["explorer_checks"]


class _ExplorerChecks:
    def __init__(self, make: Maker, world: Callable[[], World], *, seed: int) -> None:
        self.make = make
        self.world = world
        self.seed = seed

    def explore(self) -> tuple[ExplorationReport, RecordingFeatureLearner]:
        world = self.world()
        explorer = self.make(BuildContext(seed=self.seed, observation_size=world.observation_size))
        expect_built(explorer, Explorer)
        learner = RecordingFeatureLearner(world.observation_size)
        report = explorer.explore(world, learner, np.random.default_rng(self.seed))
        return report, learner

    def report(self) -> None:
        report, _ = self.explore()
        expect(
            isinstance(report, ExplorationReport),
            f"Explorer.explore returned a {type(report).__name__}, not an ExplorationReport",
        )
        for field in ("steps", "restarts", "collisions"):
            value = getattr(report, field)
            expect(
                isinstance(value, (int, np.integer)) and value >= 0,
                f"ExplorationReport.{field} must be an int >= 0; got {value!r}",
            )
        expect(
            0.0 <= report.coverage <= 1.0,
            f"ExplorationReport.coverage must be in [0, 1]; got {report.coverage!r}",
        )
        expect(
            all(isinstance(w, str) for w in report.warnings),
            "ExplorationReport.warnings must be strings",
        )

    def trains_the_learner(self) -> None:
        report, learner = self.explore()
        seen = learner.samples_seen
        expect(seen >= 1, "Explorer.explore never called learner.partial_fit")
        expect(
            seen >= report.steps,
            f"the report says {report.steps} steps but the learner saw {seen} sensations (every "
            "sensation of the exploration goes to the feature learner)",
        )

    def is_seeded(self) -> None:
        (_, a), (_, b) = self.explore(), self.explore()
        expect(
            len(a.batches) == len(b.batches)
            and all(np.array_equal(x, y) for x, y in zip(a.batches, b.batches, strict=True)),
            "two explorations with generators of the same seed fed different sensations",
        )


def explorer_checks(
    make: Maker, world: Callable[[], World], *, seed: int
) -> list[tuple[str, Callable[[], None]]]:
    c = _ExplorerChecks(make, world, seed=seed)
    return [
        ("check_explorer_report", c.report),
        ("check_explorer_trains_the_learner", c.trains_the_learner),
        ("check_explorer_is_seeded", c.is_seeded),
    ]
