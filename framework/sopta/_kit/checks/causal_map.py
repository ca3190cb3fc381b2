"""``check_causal_map``: the contract of :class:`sopta.CausalMap`."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import fields
from functools import partial
from pathlib import Path

import numpy as np

from ..._runtime.causal_map import CausalMap, OptionTransitions
from ..._runtime.interfaces import BuildContext
from ._core import Maker, bad_state_files, expect, expect_built, expect_soptaerror

__all__ = ["causal_map_checks", "random_transitions"]


def random_transitions(
    n_states: int, n_options: int, count: int, seed: int, *, goal_share: float = 0.05
) -> OptionTransitions:
    """``count`` executions with random states, options, durations, rewards and poses; a
    ``goal_share`` of them end at the goal and a few are cut by the step cap."""
    rng = np.random.default_rng(seed)
    goal = rng.random(count) < goal_share
    cut = ~goal & (rng.random(count) < 0.02)
    return OptionTransitions(
        state=rng.integers(0, n_states, count),
        option=rng.integers(0, n_options, count),
        next_state=rng.integers(0, n_states, count),
        steps=rng.integers(1, 60, count),
        reward=np.where(goal, 800.0, -5.0 * (rng.random(count) < 0.2)),
        pose=np.column_stack(
            [rng.uniform(0, 10, count), rng.uniform(0, 6, count), rng.uniform(-3, 3, count)]
        ),
        terminated=goal,
        truncated=cut,
    )


class _CausalMapChecks:
    def __init__(self, make: Maker, *, n_states: int, n_options: int, seed: int) -> None:
        self.make = make
        self.context = BuildContext(seed=seed, n_states=n_states, n_actions=n_options)
        self.n_states, self.n_options, self.seed = n_states, n_options, seed

    def fresh(self) -> CausalMap:
        causal_map = self.make(self.context)
        expect_built(causal_map, CausalMap)
        return causal_map

    def batches(self) -> list[OptionTransitions]:
        return [
            random_transitions(self.n_states, self.n_options, 50, self.seed + i) for i in range(4)
        ]

    def summary(self, causal_map: CausalMap) -> list[tuple[object, ...]]:
        """Everything the queries answer, as comparable tuples."""
        rows: list[tuple[object, ...]] = []
        for s in range(self.n_states):
            for o in range(self.n_options):
                out = causal_map.outcomes(s, o)
                rows.append(
                    (
                        s,
                        o,
                        tuple(out.next_state.tolist()),
                        tuple(out.count.tolist()),
                        tuple(np.round(out.mean_steps, 9).tolist()),
                        tuple(np.round(out.mean_reward, 9).tolist()),
                        out.terminated,
                    )
                )
            poses = causal_map.state_poses(s)
            rows.append(
                (s, None)
                if poses is None
                else (s, poses.count, round(poses.position_std, 9), round(poses.heading_std, 9))
            )
        return rows

    def attributes(self) -> None:
        causal_map = self.fresh()
        expect(
            causal_map.n_states == self.n_states and causal_map.n_options == self.n_options,
            f"CausalMap.n_states/n_options are {causal_map.n_states}/{causal_map.n_options}, "
            f"expected the context's {self.n_states}/{self.n_options}",
        )
        expect(causal_map.executions == 0, "a new CausalMap has recorded executions")
        expect(causal_map.states() == [], "a new CausalMap knows states")

    def counts_every_execution(self) -> None:
        causal_map = self.fresh()
        batches = self.batches()
        for batch in batches:
            causal_map.record(batch)
        expect(
            causal_map.executions == sum(len(b) for b in batches),
            f"CausalMap.executions is {causal_map.executions} after recording "
            f"{sum(len(b) for b in batches)} executions",
        )
        state, option, next_state = (
            int(v) for v in (batches[0].state[0], batches[0].option[0], batches[0].next_state[0])
        )
        expected = sum(
            int(
                np.sum(
                    (b.state == state)
                    & (b.option == option)
                    & (b.next_state == next_state)
                    & ~b.terminated
                    & ~b.truncated
                )
            )
            for b in batches
        )
        out = causal_map.outcomes(state, option)
        found = dict(zip(out.next_state.tolist(), out.count.tolist(), strict=True))
        expect(
            found.get(next_state, 0) == expected,
            f"CausalMap.outcomes({state}, {option}) counts {found.get(next_state, 0)} "
            f"executions to {next_state}; {expected} were recorded (goals and cut executions "
            "are not transitions)",
        )
        expect(
            list(out.count) == sorted(out.count, reverse=True),
            "CausalMap.outcomes must list the most frequent next state first",
        )

    def batch_boundaries_change_nothing(self) -> None:
        whole, split = self.fresh(), self.fresh()
        batches = self.batches()
        joined = OptionTransitions(
            *(
                np.concatenate([getattr(b, f.name) for b in batches])
                for f in fields(OptionTransitions)
            )
        )
        whole.record(joined)
        for batch in batches:
            split.record(batch)
        expect(
            self.summary(whole) == self.summary(split),
            "recording one batch and recording it in pieces gave different maps",
        )

    def save_load_round_trip(self) -> None:
        causal_map = self.fresh()
        for batch in self.batches():
            causal_map.record(batch)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "map.npz"
            causal_map.save(path)
            loaded = type(causal_map).load(path)
        expect(isinstance(loaded, CausalMap), "CausalMap.load did not give a CausalMap")
        expect(
            self.summary(loaded) == self.summary(causal_map),
            "the loaded causal map answers queries differently from the saved one",
        )

    def refuses_foreign_files(self) -> None:
        causal_map = self.fresh()
        causal_map.record(self.batches()[0])
        problems = []
        with tempfile.TemporaryDirectory() as tmp:
            root = Path(tmp)
            good = root / "good.npz"
            causal_map.save(good)
            loader = type(causal_map).load
            for what, path in bad_state_files(root, good, foreign_kind="learner"):
                problems.append(expect_soptaerror(partial(loader, path), f"CausalMap.load({what})"))
        found = [p for p in problems if p is not None]
        expect(not found, "; ".join(found))

    def reports_misuse(self) -> None:
        causal_map = self.fresh()
        bad = random_transitions(self.n_states, self.n_options, 5, self.seed)
        outside = OptionTransitions(
            bad.state,
            bad.option,
            np.full(5, self.n_states),
            bad.steps,
            bad.reward,
            bad.pose,
            np.zeros(5, dtype=bool),
            np.zeros(5, dtype=bool),
        )
        problems = [
            expect_soptaerror(
                lambda: causal_map.record(outside),
                f"CausalMap.record with next state {self.n_states} (n_states is {self.n_states})",
            ),
            expect_soptaerror(
                lambda: causal_map.outcomes(0, self.n_options),
                f"CausalMap.outcomes(0, {self.n_options}) (n_options is {self.n_options})",
            ),
        ]
        found = [p for p in problems if p is not None]
        expect(not found, "; ".join(found))


def causal_map_checks(
    make: Maker, *, n_states: int, n_options: int, seed: int
) -> list[tuple[str, Callable[[], None]]]:
    c = _CausalMapChecks(make, n_states=n_states, n_options=n_options, seed=seed)
    return [
        ("check_causal_map_attributes", c.attributes),
        ("check_causal_map_counts_every_execution", c.counts_every_execution),
        ("check_causal_map_batch_boundaries_change_nothing", c.batch_boundaries_change_nothing),
        ("check_causal_map_save_load_round_trip", c.save_load_round_trip),
        ("check_causal_map_refuses_foreign_files", c.refuses_foreign_files),
        ("check_causal_map_reports_misuse", c.reports_misuse),
    ]
