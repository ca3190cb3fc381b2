"""Learned hill climbing: hill climbing on predicted gradients, without lookahead.

The paper's Future Work: "Hill-climbing ... was done by manually sampling the feature
gradients. This is both expensive and likely to be impractical or impossible with noise or
irreversible actions. Better would be to learn to predict the gradients from experience using
standard supervised learning techniques." The law climbs like ``hill_climbing`` but asks a
predictor (``_predictors``), trained on the exploration walk, instead of the simulator: it
never calls ``peek``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sopta import (
    FeatureLearner,
    LearnedControlLaw,
    OptionContext,
    PrimitiveTransitions,
    SoptaError,
    load_state,
    save_state,
)
from sopta.compiled import LawSetting

from ._laws import inverse_of
from ._predictors import RidgeGradientPredictor, measures_in_the_sensation_space

__all__ = ["LearnedHillClimbing"]

_NAME = "learned_hill_climbing"


class LearnedHillClimbing(LearnedControlLaw):
    """Climb the activation of the winning unit ``j`` on predicted gradients.

    Per move, with ``x`` the current sensation::

        g^_a = predictor(x, j, a)          for every primitive a (no peek)
        a*   = argmax_a g^_a               (lowest index on ties; moves that just collided
                                            from here are left out)

    and take ``a*`` unless every ``g^_a <= tolerance``. The robot then reads its sensation
    ``x'`` and knows the realised change ``a_j(x') - a_j(x)`` (that is sensing, not lookahead):

    * a move that collided changed nothing; it is left out until the robot next moves;
    * a move whose realised change is ``<= 0`` was a wrong prediction: with
      ``on_drop="stop"`` (default, chosen on tuning seeds) the climb stops where it is;
      ``"undo"`` takes the inverse primitive back to the better place and stops; ``"retry"``
      steps back and leaves that primitive out until the activation next rises, so it tries
      the next-best predicted one. Without this check a wrong prediction can make the climb
      oscillate between two poses until ``max_steps``. ``stop`` needs no inverse actions.

    The climbed activation is the feature learner's own (``features.activation``): a learner
    that measures distance in an encoding of the sensation (the laplacian features) is climbed
    in that encoding, as ``hill_climbing`` climbs it; for a learner that measures distance in
    the sensation's own space (GNG, SOM) the interface fixes it to ``-||x - w_j||`` and the
    compiled kernel computes exactly that over the prototypes.

    ``target``, ``tolerance`` and ``max_steps`` are those of ``hill_climbing``. The predictor
    is fitted by :meth:`fit` on the exploration walk's transitions (the core calls it once per
    run, after the features are learned) and saved beside the features.
    """

    def __init__(
        self,
        *,
        predicts: str = "sensation",
        ridge: float = 1e-4,
        holdout: float = 0.2,
        max_transitions: int | None = 100_000,
        max_steps: int = 200,
        tolerance: float = 0.0,
        target: str = "current_winner",
        on_drop: str = "stop",
        accelerate: bool = True,
        gamma: float = 0.9,
        iterations: int = 10,
        forbid_inverse: bool = False,
    ) -> None:
        if target not in ("current_winner", "start_winner"):
            raise ValueError(f"unknown target {target!r}")
        if on_drop not in ("retry", "undo", "stop"):
            raise ValueError(f"unknown on_drop {on_drop!r}")
        if not 0.0 <= holdout < 1.0:
            raise ValueError(f"holdout must be in [0, 1), got {holdout}")
        self.predictor = RidgeGradientPredictor(predicts, ridge, accelerate, gamma, iterations)
        self.holdout = float(holdout)
        self.max_transitions = max_transitions
        self.max_steps = int(max_steps)
        self.tolerance = float(tolerance)
        self.target = target
        self.on_drop = on_drop
        #: never take the inverse of the option's primitive (as hill_climbing's forbid_inverse)
        self.forbid_inverse = bool(forbid_inverse)
        self._blocked = np.zeros(0, dtype=bool)

    # -- learning ------------------------------------------------------------------------------
    def fit(
        self, transitions: PrimitiveTransitions, features: FeatureLearner, rng: np.random.Generator
    ) -> dict[str, Any]:
        report = self.predictor.fit(transitions, features, transitions.n_actions, self.holdout)
        return {"law": _NAME, "model": "ridge", **report}

    def save(self, path: str | Path) -> None:
        save_state(
            path,
            kind="control_law",
            name=_NAME,
            arrays=self.predictor.arrays(),
            meta=self.predictor.meta(),
        )

    def load(self, path: str | Path) -> None:
        arrays, meta = load_state(path, kind="control_law", name=_NAME)
        self.predictor.restore(arrays, meta, str(path))

    # -- acting --------------------------------------------------------------------------------
    def run(self, ctx: OptionContext, action: int) -> None:
        predictor = self.predictor
        n_actions = ctx.world.n_actions
        if predictor.fitted and predictor.n_actions != n_actions:
            raise SoptaError(
                f"{_NAME}: the predictor was fitted for {predictor.n_actions} primitives, the "
                f"world has {n_actions}"
            )
        features = ctx.features
        # the sensation's own space: the kernel over the prototypes is the learner's activation
        kernel = measures_in_the_sensation_space(features)
        prototypes = features.prototypes
        blocked = self._blocked
        if len(blocked) != n_actions:
            blocked = self._blocked = np.zeros(n_actions, dtype=bool)
        blocked[:] = False
        follow_winner = self.target == "current_winner"
        unit = ctx.winner
        threshold = self.tolerance
        excluded = inverse_of(ctx, action, _NAME) if self.forbid_inverse else -1
        for _ in range(self.max_steps):
            if follow_winner:
                unit = ctx.winner
            x = ctx.observation
            if kernel:
                gains = predictor.gains(x, unit, prototypes)
            else:
                gains = predictor.gains_of(features, x, unit)
            gains[blocked] = -np.inf
            if excluded >= 0:
                gains[excluded] = -np.inf
            best = int(np.argmax(gains))  # lowest index on ties
            if not gains[best] > threshold:
                return
            if kernel:
                w = prototypes[unit]
                here = float(np.sqrt((x - w) @ (x - w)))
            else:
                here = -features.activation(x, unit)
            if not ctx.step(best):
                return
            if ctx.collided:
                blocked[best] = True
                continue
            if kernel:
                moved = ctx.observation - w
                there = float(np.sqrt(moved @ moved))
            else:
                there = -features.activation(ctx.observation, unit)
            if there < here:  # the activation rose: go on
                blocked[:] = False
                continue
            # a wrong prediction: the activation did not rise
            if self.on_drop == "stop":
                return
            back = ctx.world.inverse_action(best)
            if back is None or not ctx.step(back):
                return
            if self.on_drop == "undo":
                return
            blocked[best] = True  # retry: the next-best predicted primitive, from here

    def compiled(self, setting: LawSetting) -> Any:
        """The compiled episode path's form, or ``NotCompiled`` with the reason (the
        activation and value models run in Python; ``_compiled``)."""
        from ._compiled import compiled_learned_hill_climbing

        return compiled_learned_hill_climbing(self, setting)
