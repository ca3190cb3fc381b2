"""Hill climbing that goes on where a single primitive cannot: issue 16's candidates for
control laws whose climbs end at places (docs/places_control.md).

The paper's hill climbing "hillclimbs on the winning feature by sampling the gradient of the
feature activation in the direction of each action, and choosing and executing the action for
which the gradient was highest. It repeats this process until each action's gradient is
negative." With a differential drive (ahead, back, turn left, turn right: no sideways move)
the poses where no single primitive raises the activation need not be points: a climb can stop
on a ridge, a line of such poses, wherever it first meets it. A *compound move* is a short
sequence of primitives (turn-ahead, ahead-ahead, a sidestep left*10-ahead*4-right*10) that
reaches poses no single primitive does.

``CompoundHillClimbing`` climbs on the primitives like the paper's law and, where they are
all stuck, tries its compound moves; it takes the best one that raises the activation and
climbs on, and stops only when neither a primitive nor a compound move raises it. Every move
it takes strictly raises the climbed activation, so it cannot cycle.

How a move's activation is measured (``mode``):

* ``"lookahead"``: the simulator's privilege. A primitive is ``ctx.peek(a)``; a compound move
  ``(a_1 .. a_n)`` peeks each ``a_i`` (``n`` peeks, counted in ``ctx.peeks``) and carries the
  robot along with ``world.move`` (the motor outside the task: no step, reward or clock), then
  moves it back with the inverses. With laser noise on, those moves draw from the episode's
  noise.
* ``"sampled"``: as a robot would. Execute the move's primitives with ``ctx.step`` (real steps:
  reward, collisions, the step cap and the goal), read the sensation, and undo them with their
  inverses in reverse order (a collided step did not move the robot and is not undone). No
  peek.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sopta import ControlLaw, FeatureLearner, FloatArray, OptionContext, SoptaError

__all__ = ["CompoundHillClimbing", "compound_distances", "parse_move"]

Move = tuple[int, ...]


def parse_move(text: str, action_names: Sequence[str]) -> Move:
    """``"left*10-ahead*4-right*10"`` -> the primitives' indices (``name*k``: k times)."""
    move: list[int] = []
    for part in text.split("-"):
        name, _, times = part.partition("*")
        if name not in action_names:
            raise SoptaError(
                f"compound move {text!r}: unknown primitive {name!r} (the world's primitives: "
                f"{', '.join(action_names)})"
            )
        if times and not (times.isdigit() and int(times) >= 1):
            raise SoptaError(f"compound move {text!r}: {part!r} needs a count >= 1 after '*'")
        move.extend([list(action_names).index(name)] * (int(times) if times else 1))
    return tuple(move)


def compound_distances(rows: FloatArray, prototype: FloatArray) -> FloatArray:
    """``||x_m - w||`` for every row ``x_m`` (the sensation after move ``m``): the climbed
    activation is its negative."""
    diff = rows - prototype
    return np.sqrt(np.einsum("ij,ij->i", diff, diff))


class CompoundHillClimbing(ControlLaw):
    """Climb the winning unit's activation ``a_j(x) = -||x - w_j||`` over the primitives and,
    where no primitive raises it, over compound moves (short sequences of primitives).

    ``moves``: the compound moves as text (``parse_move``); empty: all pairs of primitives but
    an action and its inverse (12 with four primitives). ``forbid_inverse`` drops the option's
    inverse primitive from the primitives and from every compound move that contains it.
    ``target`` as the paper's law: the unit winning at each move (``current_winner``) or the
    unit that won when the climb started. Stops after ``max_steps`` moves taken, when no move
    raises the activation by more than ``tolerance``, or when the episode ends.
    """

    def __init__(
        self,
        moves: Sequence[str] = (),
        mode: str = "lookahead",
        max_steps: int = 200,
        tolerance: float = 0.0,
        target: str = "current_winner",
        forbid_inverse: bool = False,
    ) -> None:
        if mode not in ("lookahead", "sampled"):
            raise SoptaError(f"compound_hill_climbing: unknown mode {mode!r}")
        if target not in ("current_winner", "start_winner"):
            raise SoptaError(f"compound_hill_climbing: unknown target {target!r}")
        self.move_texts = tuple(moves)
        self.mode = mode
        self.max_steps = int(max_steps)
        self.tolerance = float(tolerance)
        self.target = target
        self.forbid_inverse = bool(forbid_inverse)
        self._cache: tuple[int, int, tuple[Move, ...], tuple[Move, ...]] | None = None

    def moves_for(self, world: Any, action: int) -> tuple[tuple[Move, ...], tuple[Move, ...]]:
        """(the primitives, the compound moves) this climb may take in an option built on
        ``action``. A compound move must be undone after it is measured, so every primitive
        in it needs an inverse (``World.inverse_action``): configured moves that lack one are
        an error; of the default pairs, those that lack one are not tried."""
        key = (id(world), action)
        if self._cache is not None and self._cache[:2] == key:
            return self._cache[2], self._cache[3]
        inverse = _inverse_table(world)
        excluded = inverse[action] if self.forbid_inverse else -2  # none excluded
        primitives = tuple((a,) for a in range(world.n_actions) if a != excluded)
        if self.move_texts:
            compounds = tuple(parse_move(t, world.action_names) for t in self.move_texts)
            missing = sorted(
                {world.action_names[a] for m in compounds for a in m if inverse[a] < 0}
            )
            if missing:
                raise SoptaError(
                    f"compound_hill_climbing: a compound move is undone after it is measured, "
                    f"but {type(world).__name__} gives no inverse for {', '.join(missing)} "
                    "(World.inverse_action)"
                )
        else:
            compounds = tuple(
                (a, b)
                for a in range(world.n_actions)
                for b in range(world.n_actions)
                if inverse[a] >= 0 and inverse[b] >= 0 and b != inverse[a]
            )
        compounds = tuple(m for m in compounds if excluded not in m)
        self._cache = (key[0], key[1], primitives, compounds)
        return primitives, compounds

    def run(self, ctx: OptionContext, action: int) -> None:
        primitives, compounds = self.moves_for(ctx.world, action)
        inverse = _inverse_table(ctx.world)
        if self.mode == "sampled" and min(inverse) < 0:
            names = ctx.world.action_names
            raise SoptaError(
                f"compound_hill_climbing mode 'sampled' undoes every sampled primitive, but "
                f"{type(ctx.world).__name__} gives no inverse for "
                f"{', '.join(names[a] for a, inv in enumerate(inverse) if inv < 0)} "
                "(World.inverse_action); use mode 'lookahead'"
            )
        measure = _sampled if self.mode == "sampled" else _looked_ahead
        # the interface's activation is -||x - w||, computed here from the prototypes for
        # every move at once; a learner that redefines activation() is honoured
        own_activation = type(ctx.features).activation is not FeatureLearner.activation
        unit = ctx.winner
        follow_winner = self.target == "current_winner"
        for _ in range(self.max_steps):
            if follow_winner:
                unit = ctx.winner
            prototype = ctx.features.prototypes[unit]
            here = float(compound_distances(ctx.observation[None, :], prototype)[0])
            if own_activation:
                here = -ctx.features.activation(ctx.observation, unit)
            best: Move | None = None
            for candidates in (primitives, compounds):
                rows = measure(ctx, candidates, inverse)
                if rows is None:
                    return  # the episode ended while sampling
                if len(candidates) == 0:
                    continue
                if own_activation:
                    rises = here + np.array([ctx.features.activation(r, unit) for r in rows])
                else:
                    rises = here - compound_distances(rows, prototype)
                m = int(np.argmax(rises))  # lowest index on ties
                if rises[m] > self.tolerance:
                    best = candidates[m]
                    break  # a primitive that climbs is taken before any compound move
            if best is None:
                return  # a local maximum over the primitives and the compound moves
            for a in best:
                if not ctx.step(a):
                    return


def _inverse_table(world: Any) -> tuple[int, ...]:
    """The inverse of every primitive, -1 where the world gives none (a compound move that
    needs one is not tried, or refused when configured)."""
    inverse = (world.inverse_action(a) for a in range(world.n_actions))
    return tuple(-1 if inv is None else int(inv) for inv in inverse)


def _looked_ahead(
    ctx: OptionContext, moves: Sequence[Move], inverse: tuple[int, ...]
) -> FloatArray | None:
    """The sensation after each move, by the world's lookahead (one counted peek per
    primitive of a move; the motor carries the robot along a compound move and back)."""
    rows = np.empty((len(moves), ctx.observation.shape[0]))
    for i, move in enumerate(moves):
        rows[i] = ctx.peek_path(move, inverse)
    return rows


def _sampled(
    ctx: OptionContext, moves: Sequence[Move], inverse: tuple[int, ...]
) -> FloatArray | None:
    """The sensation after each move, by executing it and undoing it (real steps); None when
    the episode ended on the way."""
    rows = np.empty((len(moves), ctx.observation.shape[0]))
    for i, move in enumerate(moves):
        undo: list[int] = []
        for a in move:
            if not ctx.step(a):
                return None
            if not ctx.collided:
                undo.append(inverse[a])
        rows[i] = ctx.observation
        for a in reversed(undo):
            if not ctx.step(a):
                return None
    return rows
