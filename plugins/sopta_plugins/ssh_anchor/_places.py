"""The SSH anchor's distinctive places: the local topology at a distinctive state, told apart
by the robot's own odometry where the topology looks the same.

At the isolated point a :class:`~._laws.PathFollowing` option ends at, the local topology of
free space is what the SSH's topological level calls the place's *view*: which ways a path
leaves. The scan gives three of the four (left, ahead, right, each open when its clearance is
beyond ``open_factor`` times the nearest wall); behind is the path the robot arrived on, and
the option "back" senses it by turning round. Places with the same signature are told apart
by the odometry at the place: the robot's dead-reckoned heading, to the quarter turn, and its
position (a place is a new one when it lies more than ``separation_m`` from every place of the
same signature and heading). Odometry is in the frame of the episode's start, so places are
the same in every episode that starts at the task's start; it is re-anchored at every place
it recognises (the hybrid SSH: a place's pose replaces the dead reckoning that led there), so
that the drift of dead reckoning under motion noise grows over one option, not an episode.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from sopta import FloatArray, PlaceModel, SoptaError, ViewEpisode, load_state, save_state

from ._scan import FRONT, LEFT, NEAREST, RIGHT, TILT_LEFT, TILT_RIGHT, ScanGeometry, tilt_of

__all__ = ["TopologyPlaces", "topology_signature"]

_NAME = "ssh_places"


def topology_signature(summary: FloatArray, open_factor: float) -> int:
    """The local topology of a scan's summary as 3 bits: left, ahead, right open (4, 2, 1)."""
    open_m = open_factor * max(float(summary[NEAREST]), 0.0)
    return (
        4 * int(summary[LEFT] > open_m)
        + 2 * int(summary[FRONT] > open_m)
        + int(summary[RIGHT] > open_m)
    )


class TopologyPlaces(PlaceModel):
    """Places from the scan's local topology and the robot's odometry.

    Args:
        n_views, n_options: views (the feature learner's units) and options.
        dim: the scan's length (its beams spread evenly over ``fov_deg``).
        max_places: the most places (the learner's states).
        open_factor: a way is open beyond this many times the nearest wall's range.
        separation_m: a place of the same signature and heading within this is the same place.
        use_odometry: tell same-looking places apart by the odometry (False: the signature
            alone, which aliases the dead ends of the T-maze).
        pseudocount: added to every next-view count when predicting.
    """

    #: the core hands ``reset`` and ``step`` the robot's odometry
    uses_odometry: ClassVar[bool] = True

    def __init__(
        self,
        n_views: int,
        n_options: int,
        dim: int,
        *,
        max_places: int = 64,
        open_factor: float = 2.0,
        separation_m: float = 1.0,
        use_odometry: bool = True,
        fov_deg: float = 180.0,
        pseudocount: float = 0.1,
    ) -> None:
        if n_views < 1 or n_options < 1 or dim < 3 or max_places < 8:
            raise SoptaError(
                "ssh_places: needs views and options >= 1, a scan of >= 3 beams and "
                f"max_places >= 8, got {n_views}, {n_options}, {dim}, {max_places}"
            )
        self.n_views, self.n_options, self.dim = int(n_views), int(n_options), int(dim)
        self.max_places = int(max_places)
        self.open_factor = float(open_factor)
        self.separation_m = float(separation_m)
        self.use_odometry = bool(use_odometry)
        self.fov_deg = float(fov_deg)
        self.pseudocount = float(pseudocount)
        self.geometry = ScanGeometry(None, self.dim, math.inf, fov_deg=self.fov_deg)
        # one row per place: signature, heading quarter (-1: no odometry), x, y
        self.keys = np.zeros((0, 2), dtype=np.int64)
        self.positions = np.zeros((0, 2))
        self.counts = np.zeros((self.max_places, self.n_options, self.n_views))
        self._place = 0
        # the odometry at the last place, and that place's pose in the places' frame
        self._anchor_odometry = np.zeros(3)
        self._anchor_pose = np.zeros(3)

    @property
    def n_places(self) -> int:
        return self.max_places

    def signature(self, observation: FloatArray) -> int:
        """The local topology at ``observation`` (3 bits: left, ahead, right open)."""
        return self._view(observation)[0]

    def _view(self, observation: FloatArray) -> tuple[int, float | None]:
        """The local topology at ``observation`` and the robot's heading relative to the walls
        beside it (None where no side wall gives one)."""
        scan = np.asarray(observation, dtype=np.float64)
        if scan.shape != (self.dim,) or not np.all(np.isfinite(scan)):
            raise SoptaError(
                f"ssh_places: a scan of {self.dim} finite ranges, got shape {scan.shape}"
            )
        summary = self.geometry.summary(scan, math.inf)
        known = not (math.isnan(summary[TILT_LEFT]) and math.isnan(summary[TILT_RIGHT]))
        return topology_signature(summary, self.open_factor), tilt_of(summary) if known else None

    def locate(self, observation: FloatArray, odometry: FloatArray | None) -> int:
        """The place at ``observation`` with the robot's ``odometry`` (x, y, theta), adding
        a place when it is a new one and there is room (else the nearest of its kind).

        The odometry is re-anchored at every place (the hybrid SSH's answer to drift): it is
        read relative to the odometry at the last place, from that place's own pose (its
        position, and a heading read off its walls: the quarter turn plus the robot's tilt to
        the walls beside it, where there are any), so that the error of dead reckoning grows
        over one option, not over the episode."""
        signature, tilt = self._view(observation)
        if odometry is None or not self.use_odometry:
            return self._place_of(signature, -1, np.zeros(2))
        reading = np.asarray(odometry, dtype=np.float64)
        if reading.shape != (3,) or not np.all(np.isfinite(reading)):
            raise SoptaError(f"ssh_places: odometry is (x, y, theta), finite; got {reading!r}")
        pose = self._from_anchor(reading)
        quarter = round(float(pose[2]) / (math.pi / 2)) % 4
        known = len(self.keys)
        place = self._place_of(signature, quarter, pose[:2])
        # re-anchor at the place: from now on, odometry is read from the place's own pose; the
        # walls say how the robot is turned there (the corridors of a place run at quarter
        # turns to each other), where dead reckoning only knows the turns it commanded
        self._anchor_odometry = reading
        heading = float(pose[2])
        if tilt is not None:
            heading += _wrap(quarter * math.pi / 2 + tilt - heading)
        position = self.positions[place] if place < known else pose[:2]
        self._anchor_pose = np.array([position[0], position[1], heading])
        return place

    def _from_anchor(self, reading: FloatArray) -> FloatArray:
        """The odometry ``reading`` in the frame of the places: its motion since the last
        place, added to that place's pose."""
        moved = reading - self._anchor_odometry
        turn = float(self._anchor_pose[2] - self._anchor_odometry[2])
        c, s = math.cos(turn), math.sin(turn)
        return np.array(
            [
                self._anchor_pose[0] + c * moved[0] - s * moved[1],
                self._anchor_pose[1] + s * moved[0] + c * moved[1],
                self._anchor_pose[2] + moved[2],
            ]
        )

    def _place_of(self, signature: int, quarter: int, xy: FloatArray) -> int:
        same = np.flatnonzero((self.keys[:, 0] == signature) & (self.keys[:, 1] == quarter))
        if len(same):
            distances = np.hypot(*(self.positions[same] - xy).T)
            nearest = int(same[int(np.argmin(distances))])
            if quarter < 0 or distances.min() <= self.separation_m:
                return nearest
        if len(self.keys) >= self.max_places:
            if len(same):
                return nearest
            return int(np.argmin(np.abs(self.keys[:, 0] - signature)))  # the closest kind
        self.keys = np.vstack([self.keys, [[signature, quarter]]])
        self.positions = np.vstack([self.positions, np.asarray(xy, dtype=np.float64)[None, :]])
        return len(self.keys) - 1

    def _start(self, odometry: FloatArray | None) -> None:
        """A new episode: the odometry's frame is the start's, and so is the places'."""
        reading = np.zeros(3) if odometry is None else np.asarray(odometry, dtype=np.float64)
        self._anchor_odometry = reading.copy()
        self._anchor_pose = reading.copy()

    def fit(self, episodes: Sequence[ViewEpisode], rng: np.random.Generator) -> dict[str, Any]:
        self.counts[:] = 0.0
        for episode in episodes:
            self._start(_odometry(episode, 0))
            place = self.locate(episode.observations[0], _odometry(episode, 0))
            for i, option in enumerate(episode.options.tolist()):
                view = int(episode.views[i + 1])
                self.counts[place, option, view] += 1.0
                place = self.locate(episode.observations[i + 1], _odometry(episode, i + 1))
        return {"places_used": len(self.keys)}

    def reset(self, view: int, observation: FloatArray, odometry: FloatArray | None = None) -> int:
        self._start(odometry)
        self._place = self.locate(observation, odometry)
        return self._place

    def step(
        self, option: int, view: int, observation: FloatArray, odometry: FloatArray | None = None
    ) -> int:
        self._place = self.locate(observation, odometry)
        return self._place

    def predict_views(self, option: int) -> FloatArray:
        row = self.counts[self._place, option] + self.pseudocount
        return np.asarray(row / row.sum())

    def save(self, path: str | Path) -> None:
        save_state(
            path,
            kind="place_model",
            name=_NAME,
            arrays={"keys": self.keys, "positions": self.positions, "counts": self.counts},
            meta={
                "n_views": self.n_views,
                "n_options": self.n_options,
                "dim": self.dim,
                "max_places": self.max_places,
                "open_factor": self.open_factor,
                "separation_m": self.separation_m,
                "use_odometry": self.use_odometry,
                "fov_deg": self.fov_deg,
                "pseudocount": self.pseudocount,
            },
        )

    @classmethod
    def load(cls, path: str | Path) -> TopologyPlaces:
        arrays, meta = load_state(path, kind="place_model", name=_NAME)
        try:
            model = cls(
                int(meta["n_views"]),
                int(meta["n_options"]),
                int(meta["dim"]),
                max_places=int(meta["max_places"]),
                open_factor=float(meta["open_factor"]),
                separation_m=float(meta["separation_m"]),
                use_odometry=bool(meta["use_odometry"]),
                fov_deg=float(meta["fov_deg"]),
                pseudocount=float(meta["pseudocount"]),
            )
        except (KeyError, TypeError, ValueError) as error:
            raise SoptaError(f"{path}: ssh_places metadata is incomplete ({error})") from error
        keys, positions, counts = (arrays.get(k) for k in ("keys", "positions", "counts"))
        if (
            keys is None
            or positions is None
            or counts is None
            or keys.ndim != 2
            or keys.shape[1] != 2
            or positions.shape != (len(keys), 2)
            or counts.shape != model.counts.shape
            or len(keys) > model.max_places
            or not np.all(np.isfinite(positions))
            or not np.all(np.isfinite(counts))
            or (len(counts) and counts.min() < 0)
        ):
            raise SoptaError(f"{path}: the ssh_places tables are missing or inconsistent")
        model.keys = np.asarray(keys, dtype=np.int64).copy()
        model.positions = np.asarray(positions, dtype=np.float64).copy()
        model.counts = np.asarray(counts, dtype=np.float64).copy()
        return model


def _wrap(angle: float) -> float:
    """``angle`` in (-pi, pi]."""
    return math.pi - (math.pi - angle) % (2 * math.pi)


def _odometry(episode: ViewEpisode, index: int) -> FloatArray | None:
    """The odometry at the episode's ``index``-th distinctive state, if it was recorded."""
    odometry = getattr(episode, "odometry", None)
    if odometry is None or len(odometry) <= index:
        return None
    return np.asarray(odometry[index], dtype=np.float64)
