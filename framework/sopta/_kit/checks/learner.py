"""``check_learner``: the contract of :class:`sopta.Learner` (SMDP, RL-Glue style)."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..._runtime.interfaces import BuildContext, Learner, State
from ._core import Maker, bad_state_files, expect, expect_built, expect_soptaerror
from .compiled import compiled_learner_check

__all__ = ["learner_checks"]

_EMPTY = np.zeros(0)


@dataclass(frozen=True)
class _Event:
    """One call of the episode script: begin, step or end (``terminated`` for end)."""

    call: str
    reward: float
    duration: int
    state: State
    terminated: bool = False


def _refused(learner: Learner, path: Path, what: str) -> str | None:
    return expect_soptaerror(lambda: learner.load(path), what)


class _LearnerChecks:
    def __init__(
        self,
        make: Maker,
        *,
        n_states: int,
        n_actions: int,
        n_features: int,
        seed: int,
        episodes: int,
    ) -> None:
        self.make = make
        self.context = BuildContext(
            seed=seed, n_states=n_states, n_actions=n_actions, n_features=n_features
        )
        self.n_states, self.n_actions, self.n_features = n_states, n_actions, n_features
        self.seed = seed
        self.episodes = episodes

    def fresh(self) -> Learner:
        learner = self.make(self.context)
        expect_built(learner, Learner)
        return learner

    def needs_features(self, learner: Learner) -> bool:
        return bool(getattr(learner, "needs_features", True))

    def states(self, learner: Learner, count: int, seed: int) -> list[State]:
        """States as the agent makes them: a winner, and activations (<= 0) unless the learner
        says ``needs_features = False``."""
        rng = np.random.default_rng(seed)
        winners = rng.integers(0, self.n_states, size=count)
        if not self.needs_features(learner):
            return [State(int(w), _EMPTY) for w in winners]
        return [State(int(w), -rng.uniform(0.0, 8.0, self.n_features)) for w in winners]

    def script(self, learner: Learner) -> list[_Event]:
        """``episodes`` short episodes: rewards of a maze task, durations of options, every
        other one ending at the goal and the rest cut by the step cap."""
        rng = np.random.default_rng(self.seed + 1)
        events: list[_Event] = []
        for episode in range(self.episodes):
            length = int(rng.integers(2, 8))
            states = self.states(learner, length + 1, self.seed * 1000 + episode)
            events.append(_Event("begin", 0.0, 0, states[0]))
            for i in range(1, length):
                reward = -5.0 if rng.random() < 0.2 else 0.0
                events.append(_Event("step", reward, int(rng.integers(1, 20)), states[i]))
            terminated = episode % 2 == 0
            final = 100.0 if terminated else float(rng.uniform(-50.0, 50.0))
            events.append(_Event("end", final, int(rng.integers(1, 20)), states[-1], terminated))
        return events

    @staticmethod
    def play(learner: Learner, events: list[_Event], *, greedy_too: bool = False) -> list[int]:
        """Feed the script; the decisions returned (begin and step), in order."""
        decisions: list[int] = []
        for event in events:
            if greedy_too:
                learner.greedy(event.state)
            if event.call == "begin":
                decisions.append(learner.begin_episode(event.state))
            elif event.call == "step":
                decisions.append(learner.step(event.reward, event.duration, event.state))
            else:
                learner.end_episode(
                    event.reward, event.duration, event.state, terminated=event.terminated
                )
        return decisions

    # -- checks -------------------------------------------------------------------------------
    def attributes(self) -> None:
        learner = self.fresh()
        gamma = getattr(learner, "gamma", None)
        expect(
            isinstance(gamma, (float, int)) and 0.0 <= gamma <= 1.0,
            f"Learner.gamma must be a number in [0, 1]; got {gamma!r}",
        )
        flag = getattr(learner, "needs_features", True)
        expect(isinstance(flag, bool), f"Learner.needs_features must be a bool; got {flag!r}")

    def decisions_in_range(self) -> None:
        learner = self.fresh()
        events = self.script(learner)
        for decision in self.play(learner, events):
            expect(
                isinstance(decision, (int, np.integer)) and 0 <= decision < self.n_actions,
                f"a decision must be an int in 0..{self.n_actions - 1}; got {decision!r}",
            )
        for state in {e.state.winner: e.state for e in events}.values():
            choice = learner.greedy(state)
            expect(
                isinstance(choice, (int, np.integer)) and 0 <= choice < self.n_actions,
                f"Learner.greedy(state) must be an int in 0..{self.n_actions - 1}; got {choice!r}",
            )

    def respects_available(self) -> None:
        """Every decision, exploring or greedy, is one of the options the state offers."""
        learner = self.fresh()
        rng = np.random.default_rng(self.seed + 2)
        masked: list[_Event] = []
        for event in self.script(learner):
            offered = rng.random(self.n_actions) < 0.5
            offered[rng.integers(self.n_actions)] = True
            state = State(event.state.winner, event.state.features, offered)
            masked.append(_Event(event.call, event.reward, event.duration, state, event.terminated))
        decisions = iter(self.play(learner, masked))
        for event in masked:
            if event.call == "end":
                continue
            assert event.state.available is not None
            choice = next(decisions)
            expect(
                bool(event.state.available[int(choice)]),
                f"Learner chose option {choice} in a State whose available mask "
                f"{event.state.available.astype(int).tolist()} does not offer it",
            )
            greedy = learner.greedy(event.state)
            expect(
                bool(event.state.available[int(greedy)]),
                f"Learner.greedy chose option {greedy}, which the State's available mask "
                f"{event.state.available.astype(int).tolist()} does not offer",
            )

    def is_seeded(self) -> None:
        a, b = self.fresh(), self.fresh()
        events = self.script(a)
        expect(
            self.play(a, events) == self.play(b, events),
            "two learners built with the same BuildContext.seed made different decisions on "
            "the same episodes",
        )

    def greedy_changes_nothing(self) -> None:
        plain, asked = self.fresh(), self.fresh()
        events = self.script(plain)
        expect(
            self.play(plain, events) == self.play(asked, events, greedy_too=True),
            "calling Learner.greedy(state) between decisions changed later decisions (greedy "
            "must not learn, explore or draw random numbers)",
        )
        state = events[-1].state
        expect(
            asked.greedy(state) == asked.greedy(state),
            "Learner.greedy gave two answers for one state",
        )

    def save_load_round_trip(self) -> None:
        original = self.fresh()
        events = self.script(original)
        begins = [i for i, e in enumerate(events) if e.call == "begin" and i >= len(events) // 2]
        half = begins[0] if begins else len(events)  # save between two episodes
        self.play(original, events[:half])
        restored = self.fresh()
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "learner.npz"
            original.save(path)
            result = restored.load(path)
        expect(result is None, "Learner.load(path) restores in place and returns None")
        for event in events:
            expect(
                restored.greedy(event.state) == original.greedy(event.state),
                "the restored learner's greedy choice differs from the saved one's",
            )
        expect(
            self.play(restored, events[half:]) == self.play(original, events[half:]),
            "after save and load, continuing gave other decisions than never stopping (save "
            "must keep the values, traces, schedules and random generator state)",
        )

    def refuses_foreign_files(self) -> None:
        learner = self.fresh()
        self.play(learner, self.script(learner)[:3])
        problems = []
        with tempfile.TemporaryDirectory() as tmp:
            root = Path(tmp)
            good = root / "good.npz"
            learner.save(good)
            target = self.fresh()
            for what, path in bad_state_files(root, good, foreign_kind="feature_learner"):
                problems.append(_refused(target, path, f"Learner.load({what})"))
        found = [p for p in problems if p is not None]
        expect(not found, "; ".join(found))

    def reports_misuse(self) -> None:
        learner = self.fresh()
        [state] = self.states(learner, 1, self.seed)
        problems = [
            expect_soptaerror(
                lambda: learner.step(0.0, 1, state), "Learner.step() before begin_episode()"
            )
        ]
        learner = self.fresh()
        learner.begin_episode(state)
        problems.append(
            expect_soptaerror(lambda: learner.step(0.0, 0, state), "Learner.step() with duration 0")
        )
        learner = self.fresh()
        learner.begin_episode(state)
        if self.needs_features(learner):
            bad = State(state.winner, np.zeros(self.n_features + 1))
            what = f"a State with {self.n_features + 1} features (n_features is {self.n_features})"
        else:
            bad = State(self.n_states, _EMPTY)
            what = f"a State with winner {self.n_states} (n_states is {self.n_states})"
        problems.append(
            expect_soptaerror(lambda: learner.step(0.0, 1, bad), f"Learner.step({what})")
        )
        found = [p for p in problems if p is not None]
        expect(not found, "; ".join(found))


def learner_checks(
    make: Maker, *, n_states: int, n_actions: int, n_features: int, seed: int, episodes: int
) -> list[tuple[str, Callable[[], None]]]:
    c = _LearnerChecks(
        make,
        n_states=n_states,
        n_actions=n_actions,
        n_features=n_features,
        seed=seed,
        episodes=episodes,
    )
    return [
        ("check_learner_attributes", c.attributes),
        ("check_learner_decisions_in_range", c.decisions_in_range),
        ("check_learner_respects_available", c.respects_available),
        ("check_learner_is_seeded", c.is_seeded),
        ("check_learner_greedy_changes_nothing", c.greedy_changes_nothing),
        ("check_learner_save_load_round_trip", c.save_load_round_trip),
        ("check_learner_refuses_foreign_files", c.refuses_foreign_files),
        ("check_learner_reports_misuse", c.reports_misuse),
        (
            "check_learner_compiled_form_agrees",
            compiled_learner_check(
                make, n_states=n_states, n_actions=n_actions, seed=seed, episodes=episodes
            ),
        ),
    ]
