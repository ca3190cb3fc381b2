"""The paper's two control laws (Spatial Semantic Hierarchy, control level).

* Trajectory following (TF) "simply repeats its primitive action until a new prototype becomes
  the winner": it carries the robot out of the current distinctive state into the
  neighbourhood of another.
* Hill climbing (HC) "hillclimbs on the winning feature by sampling the gradient of the feature
  activation in the direction of each action, and choosing and executing the action for which
  the gradient was highest. It repeats this process until each action's gradient is negative":
  it carries the robot to the distinctive state, the local maximum of the winner's activation.

Every primitive step goes through ``ctx.step`` (which checks the goal on every step), and both
laws stop as soon as the episode ends.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from sopta import ControlLaw, FeatureLearner, FloatArray, OptionContext, SoptaError
from sopta.compiled import LawSetting

__all__ = ["HillClimbing", "TrajectoryFollowing", "activation_gradients"]


class TrajectoryFollowing(ControlLaw):
    """Repeat ``action`` until the winner differs from the winner when the law started.

    Also stops after a collision (``stop_on_collision``: a collided move is undone, so
    repeating it would only collide again), after ``max_steps`` steps, or when the episode
    ends.
    """

    def __init__(self, max_steps: int = 500, stop_on_collision: bool = True) -> None:
        self.max_steps = int(max_steps)
        self.stop_on_collision = bool(stop_on_collision)

    def run(self, ctx: OptionContext, action: int) -> None:
        start_winner = ctx.winner
        stop_on_collision = self.stop_on_collision
        for _ in range(self.max_steps):
            if not ctx.step(action):
                return
            if ctx.winner != start_winner:
                return
            if stop_on_collision and ctx.collided:
                return

    def compiled(self, setting: LawSetting) -> Any:
        """The compiled episode path's form (``sopta.compiled``; ``_compiled``)."""
        from ._compiled import compiled_trajectory_following

        return compiled_trajectory_following(self, setting)


class HillClimbing(ControlLaw):
    """Climb the activation ``a_j(x) = -||x - w_j||`` of the winning unit ``j``.

    Per step, with ``x`` the current sensation and ``x_a = peek(a)`` the sensation action ``a``
    would produce (the world's lookahead, without moving)::

        g_a = a_j(x_a) - a_j(x)            for every primitive a
        a*  = argmax_a g_a                 (lowest index on ties)

    and take ``a*`` unless the climb has converged:

    * ``stop_rule="nonpositive"`` (default): stop when every ``g_a <= tolerance``. Each step
      then strictly raises the climbed activation, so the climb cannot cycle and ends at a
      local maximum with respect to the primitive actions. A move that would collide is undone,
      so its ``g_a`` is exactly 0 and never taken.
    * ``stop_rule="negative"``: the paper's wording, "until each action's gradient is
      negative": stop only when every ``g_a < -tolerance``; flat moves (``g_a = 0``, e.g. a
      collision or a turn the sensor cannot see) are taken, so on a plateau the climb runs to
      ``max_steps``.

    Which unit is climbed (``target``):

    * ``"current_winner"`` (default): ``j`` is re-read from ``ctx.winner`` before every step,
      so the climb ends at a local maximum of the unit that wins *there*: a distinctive state
      in the paper's sense (a local best match for some feature). The climbed quantity is then
      ``max_i a_i(x)``, which also rises strictly under the default rule: ``a_j(x') > a_j(x) =
      max_i a_i(x)``.
    * ``"start_winner"``: ``j`` is the winner when hill climbing started, kept to the end (the
      prototype trajectory following just reached), even if another unit wins mid-climb.

    How each ``g_a`` is measured (``mode``):

    * ``"lookahead"`` (default): ``x_a = ctx.peek(a)``, the simulator's answer to "what would
      I see", free of charge in steps, collisions and time, and counted in ``ctx.peeks``.
    * ``"sampled"``: the way a robot would, by executing ``a`` and then its inverse
      (``world.inverse_action(a)``: ahead <-> back, left <-> right) in the world, reading
      ``x_a`` in between. Every sampling step is a real primitive step (counted in the
      episode's steps, collisions and reward, and it can reach the goal); a sampled move that
      collides is not undone (the robot did not move) and its ``g_a`` is read from the fresh
      sensation at the same pose. One climbing move therefore costs up to ``2 n_actions + 1``
      primitive steps (9 in the T-maze). Without noise it climbs exactly like lookahead.

    Also stops after ``max_steps`` climbing moves or when the episode ends.

    The gradients come from a numba kernel (``accelerate=True``) or the numpy reference
    :func:`activation_gradients`; the two agree to rounding (the sums of squares are added in
    a different order), so a different choice is possible only between actions whose
    gradients tie to ~1e-15.

    ``forbid_inverse=True``: the climb never takes the inverse of the option's own primitive
    (``world.inverse_action(action)``: no ``back`` in ``tf-ahead-then-hillclimb``, no ``left``
    in ``tf-right-then-hillclimb``), and does not look at it: the high-level action goes on
    in its own direction, so hill climbing cannot undo what trajectory following did and
    carry the robot back to the distinctive state the option left.
    """

    def __init__(
        self,
        max_steps: int = 200,
        stop_rule: str = "nonpositive",
        tolerance: float = 0.0,
        target: str = "current_winner",
        accelerate: bool = True,
        mode: str = "lookahead",
        forbid_inverse: bool = False,
    ) -> None:
        if stop_rule not in ("nonpositive", "negative"):
            raise ValueError(f"unknown stop_rule {stop_rule!r}")
        if target not in ("current_winner", "start_winner"):
            raise ValueError(f"unknown target {target!r}")
        if mode not in ("lookahead", "sampled"):
            raise ValueError(f"unknown mode {mode!r}")
        self.mode = mode
        self.forbid_inverse = bool(forbid_inverse)
        self.max_steps = int(max_steps)
        self.stop_rule = stop_rule
        self.tolerance = float(tolerance)
        self.target = target
        self.accelerate = bool(accelerate)
        # strict: converged when every g_a < -tolerance; else when every g_a <= tolerance
        self._strict = stop_rule == "negative"
        self._threshold = -self.tolerance if self._strict else self.tolerance
        self._buffer: FloatArray | None = None

    def run(self, ctx: OptionContext, action: int) -> None:
        features = ctx.features
        n_actions = ctx.world.n_actions
        # The activation is the interface's -||x - w||: use the prototypes directly, through
        # one scratch buffer (rows: the n_actions lookaheads, then the current sensation), so
        # no array is allocated per peek; a learner that redefines activation() is honoured.
        fast = type(features).activation is FeatureLearner.activation
        buffer = self._buffer
        if fast and (buffer is None or buffer.shape != (n_actions + 1, features.dim)):
            buffer = self._buffer = np.empty((n_actions + 1, features.dim))
        unit = ctx.winner
        follow_winner = self.target == "current_winner"
        threshold = self._threshold
        strict = self._strict
        accelerate = self.accelerate
        inverse = _every_inverse(ctx) if self.mode == "sampled" else None
        # the option's inverse primitive, never taken nor looked at (-1: none is excluded)
        excluded = inverse_of(ctx, action, "hill_climbing") if self.forbid_inverse else -1
        for _ in range(self.max_steps):
            if follow_winner:
                unit = ctx.winner
            if inverse is not None:
                sampled = _sample_gradients(ctx, unit, inverse, excluded)
                if sampled is None:
                    return  # the episode ended while sampling
                best = int(np.argmax(sampled))  # lowest index on ties
                best_gradient = float(sampled[best])
            elif fast:
                assert buffer is not None
                for a in range(n_actions):
                    if a == excluded:
                        buffer[a] = np.inf  # gradient -inf: never the best move
                    else:
                        buffer[a] = ctx.peek(a)
                buffer[n_actions] = ctx.observation
                if accelerate:
                    best, best_gradient = _climb_direction(buffer, features.prototypes[unit])
                else:
                    gradients = activation_gradients(buffer, features.prototypes[unit])
                    best = int(np.argmax(gradients))  # lowest index on ties
                    best_gradient = float(gradients[best])
            else:
                here = features.activation(ctx.observation, unit)
                gradients = np.array(
                    [
                        -np.inf if a == excluded else features.activation(ctx.peek(a), unit) - here
                        for a in range(n_actions)
                    ]
                )
                best = int(np.argmax(gradients))
                best_gradient = float(gradients[best])
            if (best_gradient < threshold) if strict else (best_gradient <= threshold):
                return
            if not ctx.step(best):
                return

    def compiled(self, setting: LawSetting) -> Any:
        """The compiled episode path's form, or ``NotCompiled`` with the reason (mode
        ``sampled`` and target ``start_winner`` run in Python; ``_compiled``)."""
        from ._compiled import compiled_hill_climbing

        return compiled_hill_climbing(self, setting)


def _every_inverse(ctx: OptionContext) -> tuple[int, ...]:
    """Each primitive's inverse, from what the context tells a law of its world; refused
    unless the world gives one for every primitive (mode 'sampled' undoes each it samples)."""
    world = ctx.world
    inverse = tuple(world.inverse_action(a) for a in range(world.n_actions))
    missing = [world.action_names[a] for a, inv in enumerate(inverse) if inv is None]
    if missing:
        raise SoptaError(
            f"hill_climbing mode 'sampled' needs every primitive to have an inverse, but "
            f"the world gives none for {', '.join(missing)} "
            "(World.inverse_action); use mode 'lookahead'"
        )
    return tuple(int(inv) for inv in inverse if inv is not None)


def inverse_of(ctx: OptionContext, action: int, law: str) -> int:
    """The primitive that undoes ``action`` (what ``forbid_inverse`` never takes); refused,
    naming ``law``, where the world gives none."""
    inverse = ctx.world.inverse_action(action)
    if inverse is None:
        raise SoptaError(
            f"{law}: forbid_inverse needs the inverse of primitive {action} "
            "(World.inverse_action), and the world gives none"
        )
    return int(inverse)


def _sample_gradients(
    ctx: OptionContext, unit: int, inverse: tuple[int, ...], excluded: int = -1
) -> FloatArray | None:
    """``g_a = a_j(x_a) - a_j(x)`` for every primitive but ``excluded`` (-inf), measured by
    taking ``a`` and then its inverse; None when the episode ended on the way (goal or step
    cap)."""
    features = ctx.features
    here = features.activation(ctx.observation, unit)
    gradients = np.empty(len(inverse))
    for a, back in enumerate(inverse):
        if a == excluded:
            gradients[a] = -np.inf
            continue
        if not ctx.step(a):
            return None
        gradients[a] = features.activation(ctx.observation, unit) - here
        if ctx.collided:
            continue  # the move was undone: the robot is where it was
        if not ctx.step(back):
            return None
    return gradients


@njit(cache=True)
def _climb_direction(rows: FloatArray, prototype: FloatArray) -> tuple[int, float]:
    """The best action and its gradient ``g_a = ||x - w|| - ||x_a - w||`` (lowest index on
    ties), with ``rows = [x_0 .. x_{n-1}, x]``: one pass, no allocation."""
    n_actions = rows.shape[0] - 1
    dim = rows.shape[1]
    here = 0.0
    for j in range(dim):
        diff = rows[n_actions, j] - prototype[j]
        here += diff * diff
    here = np.sqrt(here)
    best = 0
    best_gradient = -np.inf
    for a in range(n_actions):
        total = 0.0
        for j in range(dim):
            diff = rows[a, j] - prototype[j]
            total += diff * diff
        gradient = here - np.sqrt(total)
        if gradient > best_gradient:
            best = a
            best_gradient = gradient
    return best, best_gradient


def activation_gradients(rows: FloatArray, prototype: FloatArray) -> FloatArray:
    """Numpy reference: ``g_a = a(x_a) - a(x) = ||x - w|| - ||x_a - w||`` for every action,
    with ``rows = [x_0 .. x_{n-1}, x]``."""
    diff = rows - prototype
    distances = np.sqrt(np.einsum("ij,ij->i", diff, diff))
    return distances[-1] - distances[:-1]
