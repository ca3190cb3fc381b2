"""The SSH's hand-made control laws: "follow the path leaving in direction d".

Kuipers' Spatial Semantic Hierarchy moves between distinctive states with two kinds of law
(Kuipers & Byun 1991; Kuipers, AIJ 119, 2000): *path following* "follows a path" (a
corridor's midline, balancing the clearance to the walls on either side) "until the local
topology changes" (an opening appears beside the robot, or the corridor ends ahead), and
*hill climbing* then moves the robot "to the local maximum of a distinctiveness measure", an
isolated point that it reaches from anywhere nearby. These are the laws the paper set out to
replace by learned ones; sopta keeps them as the anchor its learned places are measured
against (docs/places.md, "The SSH anchor").

Everything here reads only the robot's scan (``ctx.observation``), its bumper
(``ctx.collided``) and its own motion commands, counted as it gives them: a translation of
``step_m`` per "ahead" that did not collide and a turn of ``turn_deg`` per "left" or
"right" (the nominal motion a wheeled robot's odometry integrates). The laser sees only the
forward 180 degrees; the law senses behind by turning (counted as steps): "follow the path
leaving behind" turns the robot round with 2 x 90 degrees of turns and looks.
"""

from __future__ import annotations

import math

import numpy as np

from sopta import ControlLaw, OptionContext, SoptaError

from ._scan import (
    FAR_LEFT,
    FAR_RIGHT,
    FRONT,
    LEFT,
    NEAREST,
    RIGHT,
    TILT_LEFT,
    TILT_RIGHT,
    ScanGeometry,
    tilt_of,
)
from ._scan import half_width as corridor_half_width

__all__ = [
    "DistinctivenessClimb",
    "MidlineFollowing",
    "PathFollowing",
    "Primitives",
    "TopologyChange",
]

#: the turn (in quarter turns, counter-clockwise) that faces each direction of leaving
DIRECTIONS = {"ahead": 0, "left": 1, "right": -1, "back": 2}


class Primitives:
    """The four primitives a law needs, found by name among the world's actions."""

    __slots__ = ("ahead", "back", "left", "right")

    def __init__(self, action_names: tuple[str, ...]) -> None:
        missing = [name for name in DIRECTIONS if name not in action_names]
        if missing:
            raise SoptaError(
                f"ssh_path: the world has no primitive named {', '.join(missing)} "
                f"(its actions: {', '.join(action_names)}); the SSH's laws drive with "
                "ahead, back, left and right"
            )
        self.ahead = action_names.index("ahead")
        self.back = action_names.index("back")
        self.left = action_names.index("left")
        self.right = action_names.index("right")


class MidlineFollowing:
    """Path following along a corridor's midline: balance the left and right clearances.

    The robot's heading relative to the corridor (``tilt``) is read from the side walls'
    lines, and the lateral error from the perpendicular clearances, corrected for the tilt so
    that turning in place does not change it: ``e = (left - right) cos(tilt) / 2`` (positive:
    the midline is to the left). The law asks for a heading towards the midline, ``gain * e``
    capped at ``max_deg``, and turns by one primitive when the heading is off it by more than
    ``0.55`` of a turn (a turn then lands within the band, so the law does not turn back and
    forth in place); otherwise it drives ahead. Where a side is open there is nothing to
    balance: it keeps the heading of the wall it has, or drives straight on.
    """

    __slots__ = ("_band", "_max", "gain")

    def __init__(self, gain_deg_per_m: float, max_deg: float, turn_deg: float) -> None:
        self.gain = math.radians(gain_deg_per_m)
        self._max = math.radians(max_deg)
        self._band = 0.55 * math.radians(turn_deg)

    def command(self, summary: np.ndarray, open_m: float, keys: Primitives) -> int:
        """The primitive that keeps to the midline; sides beyond ``open_m`` are open (and
        with one open, there is no midline to balance: ``inf`` never balances)."""
        left, right = summary[LEFT], summary[RIGHT]
        closed = left <= open_m and right <= open_m and not math.isinf(open_m)
        tilts = [t for t in (summary[TILT_LEFT], summary[TILT_RIGHT]) if not math.isnan(t)]
        if not tilts:
            return keys.ahead  # no wall to steer by: straight on
        tilt = sum(tilts) / len(tilts)
        wanted = 0.0
        if closed:
            lateral = (left - right) * math.cos(tilt) / 2  # tilt-corrected, as half_width
            wanted = max(-self._max, min(self._max, self.gain * lateral))
        error = tilt - wanted
        if error > self._band:
            return keys.right
        if error < -self._band:
            return keys.left
        return keys.ahead


class TopologyChange:
    """The local topology of free space changes: an opening appears beside the robot (a
    perpendicular clearance beyond ``open_factor`` times the corridor's half-width), or the
    corridor ends ahead (the free distance ahead falls to the half-width)."""

    __slots__ = ("open_factor",)

    #: what the detector says
    NONE, OPENING, END = 0, 1, 2

    def __init__(self, open_factor: float) -> None:
        self.open_factor = float(open_factor)

    def open_m(self, half_width: float) -> float:
        """The clearance beyond which a side is open."""
        return self.open_factor * half_width

    def opened(self, summary: np.ndarray, half_width: float) -> tuple[bool, bool]:
        """(left open, right open)."""
        limit = self.open_m(half_width)
        return bool(summary[LEFT] > limit), bool(summary[RIGHT] > limit)

    def detect(self, summary: np.ndarray, half_width: float) -> int:
        left, right = self.opened(summary, half_width)
        if left or right:
            return self.OPENING
        if summary[FRONT] <= half_width:
            return self.END
        return self.NONE


class DistinctivenessClimb:
    """Hill climbing along the path to the local maximum of a distinctiveness measure.

    * At an opening, the measure is the balance of the opening about the robot: ``-|f - s|``,
      with ``f`` the forward offset of the opening's far edge in the scan (where the side wall
      resumes, or the wall ahead) and ``s`` the distance the robot has driven since the
      opening appeared beside it (its near edge, now behind: the robot's own motion says
      where). It peaks at the middle of the opening: the centre of a junction or a corner.
    * Where the corridor ends, the measure is ``-|front - (left + right) / 2|``: equal
      distance to the three walls, the dead end's isolated point.

    Each move is one primitive (ahead or back), taken while it raises the measure; the climb
    stops when no move does (the measure changes by up to two steps per move, so it stops
    within a step of the peak), on a collision, or after ``max_steps`` moves.
    """

    __slots__ = ("max_steps", "step_m")

    def __init__(self, step_m: float, max_steps: int) -> None:
        self.step_m = float(step_m)
        self.max_steps = int(max_steps)

    def climb(
        self,
        ctx: OptionContext,
        law: PathFollowing,
        event: int,
        sides: tuple[bool, bool],
        half_width: float,
    ) -> None:
        keys = law.keys
        step = self.step_m
        travelled = 0.0
        open_m = law.topology.open_m(half_width)
        for _ in range(self.max_steps):
            summary = law.summary(ctx.observation, open_m)
            if event == TopologyChange.OPENING:
                far = min(
                    summary[FAR_LEFT] if sides[0] else math.inf,
                    summary[FAR_RIGHT] if sides[1] else math.inf,
                )
                if math.isinf(far):
                    return  # the opening has no far edge in sight: stay where it appeared
                off = far - travelled
            else:
                off = summary[FRONT] - corridor_half_width(summary)
            if abs(off) <= step:
                return  # no move raises the measure
            action = keys.ahead if off > 0 else keys.back
            if not ctx.step(action):
                return
            if ctx.collided:
                return
            travelled += step if action == keys.ahead else -step


class PathFollowing(ControlLaw):
    """The SSH's high-level action, "follow the path leaving in direction d".

    ``run(ctx, action)`` takes the option's primitive as the direction of leaving (``ahead``,
    ``left``, ``right``, ``back``, relative to the heading at the distinctive state):

    1. Turn to face it (quarter turns of ``turn_deg`` primitives: ``back`` is two, which is how
       the robot, whose laser sees the forward 180 degrees, senses what is behind it).
    2. If no path leaves that way (the free distance ahead is within ``open_factor`` times the
       clearance), turn back and stop: the option has no path to follow.
    3. Leave the distinctive state: follow the midline until both sides are closed again (the
       robot is on a path) or at most ``leave_steps`` steps.
    4. Follow the midline (:class:`MidlineFollowing`) until the local topology changes
       (:class:`TopologyChange`), a collision, or ``follow_steps`` steps.
    5. Hill-climb on the distinctiveness measure (:class:`DistinctivenessClimb`) to the
       isolated point, and face along the path there (turn in place to the walls' heading).

    Every step goes through ``ctx.step``; the law stops as soon as the episode ends.
    """

    def __init__(
        self,
        *,
        step_m: float = 0.025,
        turn_deg: float = 9.0,
        open_factor: float = 2.0,
        gain_deg_per_m: float = 180.0,
        max_heading_deg: float = 18.0,
        leave_steps: int = 200,
        follow_steps: int = 400,
        climb_steps: int = 100,
        accelerate: bool = True,
    ) -> None:
        if step_m <= 0 or not 0 < turn_deg <= 90:
            raise SoptaError(
                f"ssh_path: step_m must be > 0 and turn_deg in (0, 90], got {step_m}, {turn_deg}"
            )
        self.step_m = float(step_m)
        self.turn_deg = float(turn_deg)
        self.quarter = max(1, round(90.0 / self.turn_deg))
        self.topology = TopologyChange(open_factor)
        self.midline = MidlineFollowing(gain_deg_per_m, max_heading_deg, turn_deg)
        self.climber = DistinctivenessClimb(step_m, climb_steps)
        self.leave_steps = int(leave_steps)
        self.follow_steps = int(follow_steps)
        self.accelerate = bool(accelerate)
        self.keys: Primitives = Primitives(("ahead", "back", "left", "right"))
        self._geometry: ScanGeometry | None = None
        self._sensor: object = None

    def summary(self, observation: np.ndarray, open_m: float) -> np.ndarray:
        assert self._geometry is not None
        # the far edge of an opening lies beyond its near edge, which is two steps behind
        # at most when the opening appears
        return self._geometry.summary(
            observation, open_m, 2 * self.step_m, accelerate=self.accelerate
        )

    def _bind(self, ctx: OptionContext) -> None:
        """Read the world's primitives and the scan's bearings once per sensor."""
        sensor = ctx.world.sensor
        if sensor is self._sensor and self._geometry is not None:
            return
        self.keys = Primitives(tuple(ctx.world.action_names))
        self._geometry = ScanGeometry(
            getattr(sensor, "angles", None),
            int(sensor.size),
            float(getattr(sensor, "max_value", math.inf)),
        )
        self._sensor = sensor

    def _turn(self, ctx: OptionContext, quarters: int) -> bool:
        """Turn by ``quarters`` quarter turns (counter-clockwise positive); False once the
        episode has ended."""
        action = self.keys.left if quarters > 0 else self.keys.right
        for _ in range(abs(quarters) * self.quarter):
            if not ctx.step(action):
                return False
        return True

    def run(self, ctx: OptionContext, action: int) -> None:
        self._bind(ctx)
        name = ctx.world.action_names[action]
        quarters = DIRECTIONS.get(name)
        if quarters is None:
            raise SoptaError(f"ssh_path: no direction of leaving for the primitive {name!r}")
        keys, topology = self.keys, self.topology
        # the clearance here: the half-width of the corridor the place lies on
        half_width = float(self.summary(ctx.observation, math.inf)[NEAREST])
        if not self._turn(ctx, quarters):
            return
        ahead = self.summary(ctx.observation, math.inf)
        if ahead[FRONT] <= topology.open_m(half_width):
            # no path leaves this way: face as before and stop (looking ahead from where it
            # stands takes a glance to either side, so that the option takes a step)
            if quarters == 0 and ctx.step(keys.left):
                ctx.step(keys.right)
            elif quarters != 0:
                self._turn(ctx, -quarters)
            if not ctx.done:
                self._align(ctx)  # the turns erred: face along the path again
            return
        # leave the distinctive state: until the robot has been between two walls again for
        # half a half-width (so that the opening it left is behind it, out of its side beams)
        settle = max(1, round(0.5 * half_width / self.step_m))
        between = 0
        for _ in range(self.leave_steps):
            summary = self.summary(ctx.observation, math.inf)
            if summary[FRONT] <= half_width:
                break
            between = between + 1 if topology.opened(summary, half_width) == (False, False) else 0
            if between > settle:
                break
            # no balancing until the walls are on both sides: drive on the heading of a wall
            if not ctx.step(self.midline.command(summary, math.inf, keys)):
                return
            if ctx.collided:
                break
        # follow the path until the local topology changes
        event = TopologyChange.END
        sides = (False, False)
        for _ in range(self.follow_steps):
            summary = self.summary(ctx.observation, math.inf)
            open_m = topology.open_m(half_width)
            if summary[LEFT] <= open_m and summary[RIGHT] <= open_m:
                half_width = corridor_half_width(summary)
            event = topology.detect(summary, half_width)
            if event != TopologyChange.NONE:
                sides = topology.opened(summary, half_width)
                break
            if not ctx.step(self.midline.command(summary, topology.open_m(half_width), keys)):
                return
            if ctx.collided:
                event = TopologyChange.END
                break
        else:
            return  # followed as far as allowed: no place in sight
        self.climber.climb(ctx, self, event, sides, half_width)
        if not ctx.done:
            self._align(ctx)

    def _align(self, ctx: OptionContext) -> None:
        """Face along the path at the distinctive state: turn in place while the walls beside
        the robot say it is turned from them by more than the midline law's band (a few turns
        at most; nothing where no side wall gives the heading)."""
        band = 0.55 * math.radians(self.turn_deg)
        for _ in range(4):
            summary = self.summary(ctx.observation, math.inf)
            if math.isnan(summary[TILT_LEFT]) and math.isnan(summary[TILT_RIGHT]):
                return
            tilt = tilt_of(summary)
            if abs(tilt) <= band:
                return
            if not ctx.step(self.keys.right if tilt > 0 else self.keys.left):
                return
