"""Where do options end in one view, and what ends their climbs? A diagnostic of issue 16
(docs/places.md, docs/places_control.md).

Learns one feature set of a config, runs ``EPISODES`` episodes of random options from the
world's start (as a place model's exploration does), and for every view (winner where an
option ended) measures the spread of the end positions (the simulator's pose: a privilege of
this diagnostic), three ways:

* over all its executions (what ``sopta inspect`` reports as the spread);
* within each history context (previous view, option, view): what the best history place
  model could reach;
* within each of k = 2 and 3 clusters of the end positions (k-means): what separating a view
  into k places, however it is done, could reach. If the spread stays large at k = 3, the view
  is not a few aliased places but a smear: hill climbing ends anywhere in it.

It also prints the heading spread (circular standard deviation) per view, the share of
executions that go to their (view, option)'s most frequent next view, and the decisions
(option executions) per episode.

``--why`` adds the stop-reason diagnostic: for the first ``WHY_LIMIT`` executions, at the
end pose (on a second world placed there, so the episode is not disturbed) with the winner
``j`` there,

* whether some primitive the climb may take (not the option's inverse under
  ``forbid_inverse``) still raises ``a_j`` (the climb hit its ``max_steps`` cap) or none does
  (a local maximum over the primitives);
* whether some pair of primitives raises ``a_j`` (a ridge: two moves climb where one cannot);
* whether some pose within 10 cm and 18 degrees (a 5 x 5 x 5 grid) has a higher ``a_j``;
* the distance reached, ``||x - w_j||``, against the smallest distance of that unit over
  ``FREE_POSES`` random free poses (1.0: the best the map offers), and how many metres the end
  position lies from that best pose.

``--landscape`` describes the features themselves, whatever the control law: on a grid of free
poses (10 cm, 9 degrees: the turn of one primitive) it counts, for every unit, the grid poses
where the unit wins and its activation is at least the winning activation at all 26 grid
neighbours (the local
maxima a climb on this grid could end at: hill climbing on the current winner climbs
``max_i a_i``) and the spread of their positions. Many maxima
metres apart mean no local climb ends at one place per view.

Extra arguments are config overrides (``agent.actions.laws=[...]``); ``--`` starts another
candidate measured on the same features.

    python tools/place_spread.py configs/sopta.yaml [seed] [episodes] [--why] [--landscape]
        [overrides ...]
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from sopta import SoptaError
from sopta._config.models import load_experiment
from sopta._experiment.assembly import build_agent, build_world, learn_features, seeds_for
from sopta._runtime.options import OptionContext

WHY_LIMIT = 1500
FREE_POSES = 20_000


def spread(points: np.ndarray) -> float:
    return float(np.sqrt(points[:, 0].var() + points[:, 1].var()))


def heading_spread_deg(theta: np.ndarray) -> float:
    """Circular standard deviation sqrt(-2 ln R) in degrees."""
    length = float(np.hypot(np.cos(theta).mean(), np.sin(theta).mean()))
    return float(np.degrees(np.sqrt(-2.0 * np.log(max(length, 1e-12)))))


def kmeans_spread(points: np.ndarray, k: int, rng: np.random.Generator) -> float:
    """Mean within-cluster spread (weighted by cluster size) of k-means on ``points``."""
    best = np.inf
    for _ in range(5):
        centres = points[rng.choice(len(points), k, replace=False)]
        for _ in range(30):
            label = np.argmin(((points[:, None] - centres[None]) ** 2).sum(-1), axis=1)
            centres = np.stack(
                [points[label == j].mean(0) if (label == j).any() else centres[j] for j in range(k)]
            )
        sse = sum(((points[label == j] - centres[j]) ** 2).sum() for j in range(k))
        best = min(best, sse)
    return float(np.sqrt(best / len(points)))


def distance(x: np.ndarray, prototype: np.ndarray) -> float:
    return float(np.sqrt(((x - prototype) ** 2).sum()))


class StopDiagnostic:
    """Why a climb ended, judged at its end pose on a probe world (privileged: peeks and
    placements that no robot has)."""

    def __init__(self, probe: Any, features: Any, rng: np.random.Generator) -> None:
        self.probe = probe
        self.features = features
        self.prototypes = features.prototypes
        self.inverse = [probe.inverse_action(a) for a in range(probe.n_actions)]
        best = np.full(len(self.prototypes), np.inf)
        self.best_position = np.zeros((len(self.prototypes), 2))
        for _ in range(FREE_POSES):
            pose = probe.sample_free_pose(rng)
            x = probe.place(pose)
            d = np.sqrt(((self.prototypes - x) ** 2).sum(axis=1))
            closer = d < best
            best[closer] = d[closer]
            self.best_position[closer] = pose[:2]
        self.best = best
        self.rows: list[tuple[bool, bool, bool, float, float]] = []

    def judge(self, pose: np.ndarray, excluded: int) -> None:
        probe = self.probe
        x = probe.place(pose)
        unit = self.features.winner(x)
        w = self.prototypes[unit]
        here = distance(x, w)
        allowed = [a for a in range(probe.n_actions) if a != excluded]
        primitive = any(distance(probe.peek(a), w) < here for a in allowed)
        pair = False
        for first in allowed:
            probe.move(first)
            pair = any(distance(probe.peek(a), w) < here for a in allowed)
            probe.place(pose)
            if pair:
                break
        nearby = False
        for dx in np.linspace(-0.1, 0.1, 5):
            for dy in np.linspace(-0.1, 0.1, 5):
                for dt in np.radians(np.linspace(-18.0, 18.0, 5)):
                    try:
                        y = probe.place(pose + np.array([dx, dy, dt]))
                    except SoptaError:  # not free: outside the map or in a wall
                        continue
                    if distance(y, w) < here - 1e-9:
                        nearby = True
                        break
                if nearby:
                    break
            if nearby:
                break
        away = float(np.hypot(*(pose[:2] - self.best_position[unit])))
        self.rows.append((primitive, pair, nearby, here / max(self.best[unit], 1e-9), away))

    def report(self) -> None:
        rows = np.array(self.rows, dtype=float)
        n = len(rows)
        cap = rows[:, 0].mean()
        local = rows[:, 0] == 0
        print(f"  stop reasons over {n} executions (at the end pose, winner there):")
        print(f"    a primitive still climbs (the max_steps cap):             {cap:.1%}")
        print(f"    a local maximum over the primitives:                      {local.mean():.1%}")
        if local.any():
            print(
                f"      of those, a pair of primitives climbs (a ridge):          "
                f"{rows[local, 1].mean():.1%}"
            )
            print(
                f"      of those, a pose within 10 cm and 18 deg is better:      "
                f"{rows[local, 2].mean():.1%}"
            )
        ratio = rows[:, 3]
        print(
            "    distance to the prototype reached / best over free poses: median "
            f"{np.median(ratio):.2f}, quartiles {np.quantile(ratio, 0.25):.2f}-"
            f"{np.quantile(ratio, 0.75):.2f}"
        )
        print(
            "    metres from the end position to that best free pose:       median "
            f"{np.median(rows[:, 4]):.2f}"
        )


def landscape(probe: Any, features: Any, cell: float = 0.1, headings: int = 40) -> None:
    """Local maxima of every unit's activation on a grid of free poses (see the module)."""
    x0, y0, x1, y1 = _bounds(probe)
    xs = np.arange(x0 + cell / 2, x1, cell)
    ys = np.arange(y0 + cell / 2, y1, cell)
    thetas = np.linspace(-np.pi, np.pi, headings, endpoint=False)
    prototypes = features.prototypes
    act = np.full((len(xs), len(ys), headings), -np.inf)
    win = np.full((len(xs), len(ys), headings), -1)
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            for k, theta in enumerate(thetas):
                try:
                    scan = probe.place(np.array([x, y, theta]))
                except SoptaError:
                    break  # the position is not free: no heading is
                d = np.sqrt(((prototypes - scan) ** 2).sum(axis=1))
                win[i, j, k] = int(np.argmin(d))
                act[i, j, k] = -d[win[i, j, k]]
    free = win >= 0
    peak = free.copy()
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            for dk in (-1, 0, 1):
                if di == dj == dk == 0:
                    continue
                shifted = np.full_like(act, -np.inf)
                src = act[max(di, 0) : len(xs) + min(di, 0), max(dj, 0) : len(ys) + min(dj, 0)]
                shifted[
                    max(-di, 0) : len(xs) + min(-di, 0), max(-dj, 0) : len(ys) + min(-dj, 0)
                ] = src
                shifted = np.roll(shifted, -dk, axis=2)  # headings wrap around
                peak &= act >= shifted
    counts, spreads = [], []
    for unit in range(len(prototypes)):
        here = peak & (win == unit)
        if not here.any():
            continue
        i, j, _ = np.nonzero(here)
        counts.append(len(i))
        spreads.append(spread(np.stack([xs[i], ys[j]], axis=1)))
    print(
        f"  landscape on a {cell:g} m x {360 / headings:g} deg grid of free poses: "
        f"{int(free.sum())} poses, {len(counts)} units with a local maximum"
    )
    print(
        f"    local maxima per unit: median {np.median(counts):.0f} "
        f"(quartiles {np.quantile(counts, 0.25):.0f}-{np.quantile(counts, 0.75):.0f}); "
        f"spread of their positions: median {np.median(spreads):.2f} m"
    )


def _bounds(world: Any) -> tuple[float, float, float, float]:
    rng = np.random.default_rng(0)
    points = np.array([world.sample_free_pose(rng)[:2] for _ in range(5000)])
    return (*points.min(axis=0).tolist(), *points.max(axis=0).tolist())


def measure(
    experiment: Any, features: Any, seeds: dict[str, int], episodes: int, why: bool
) -> None:
    condition = next(c for c in experiment.conditions.values() if c.actions.type == "options")
    agent = build_agent(
        condition, experiment.registry, features, config_dir=experiment.config_dir, seeds=seeds
    )
    diagnostic = None
    if why:
        probe = build_world(condition, experiment.registry, experiment.config_dir, seeds["world"])
        diagnostic = StopDiagnostic(probe, features, np.random.default_rng(0))
    rng = np.random.default_rng(seeds["places"])
    rows = []  # previous view, option, view, x, y, theta
    decisions = []
    for _ in range(episodes):
        ctx = OptionContext(agent.world, features, 1.0, agent.world.reset(rng))
        n = 0
        while not ctx.done:
            option = int(rng.integers(len(agent.options)))
            ctx.begin_option()
            before = ctx.winner
            chosen = agent.options[option]
            chosen.execute(ctx)
            n += 1
            if ctx.done:
                break
            pose = agent.world.pose
            rows.append((before, option, ctx.winner, *pose.tolist()))
            if diagnostic is not None and len(diagnostic.rows) < WHY_LIMIT:
                law = getattr(chosen, "laws", (None,))[-1]
                action = int(getattr(chosen, "action", -1))
                excluded = (
                    agent.world.inverse_action(action)
                    if getattr(law, "forbid_inverse", False) and action >= 0
                    else -1
                )
                diagnostic.judge(pose, excluded)
        decisions.append(n)
    data = np.array(rows)
    views = data[:, 2].astype(int)
    k_rng = np.random.default_rng(0)
    whole, headings, context, k2, k3 = [], [], [], [], []
    for v in np.unique(views):
        here = data[views == v]
        if len(here) < 10:
            continue
        points = here[:, 3:5]
        whole.append(spread(points))
        headings.append(heading_spread_deg(here[:, 5]))
        keys = here[:, 0] * 1000 + here[:, 1]
        inside = [
            (spread(points[keys == key]), int((keys == key).sum()))
            for key in np.unique(keys)
            if (keys == key).sum() >= 5
        ]
        if inside:
            context.append(np.average([s for s, _ in inside], weights=[n for _, n in inside]))
        k2.append(kmeans_spread(points, 2, k_rng))
        k3.append(kmeans_spread(points, 3, k_rng))
    pairs = Counter(zip(data[:, 0].astype(int), data[:, 1].astype(int), strict=True))
    outcomes = Counter(zip(data[:, 0].astype(int), data[:, 1].astype(int), views, strict=True))
    top = sum(max(c for (s, o, _), c in outcomes.items() if (s, o) == pair) for pair in pairs)
    print(
        f"{len(data)} executions over {episodes} episodes, {len(whole)} views reached at least "
        f"10 times, median {np.median(decisions):.0f} decisions per episode"
    )
    print(f"median spread of the end positions in one view:               {np.median(whole):.2f} m")
    within = np.median(context)
    print(f"  within one (previous view, option, view) context (>= 5 times): {within:.2f} m")
    print(f"  within k-means clusters, k = 2:                              {np.median(k2):.2f} m")
    print(f"  within k-means clusters, k = 3:                              {np.median(k3):.2f} m")
    print(
        f"median heading spread of the end poses in one view:          "
        f"{np.median(headings):.0f} deg"
    )
    print(f"executions to their (view, option)'s most frequent next view:  {top / len(data):.1%}")
    if diagnostic is not None:
        diagnostic.report()


def main(argv: list[str]) -> None:
    config, rest = argv[0], argv[1:]
    numbers = []
    while rest and rest[0].isdigit() and len(numbers) < 2:
        numbers.append(int(rest.pop(0)))
    seed, episodes = (numbers + [100, 100][len(numbers) :])[:2]
    why = "--why" in rest
    grid = "--landscape" in rest
    rest = [a for a in rest if a not in ("--why", "--landscape")]
    candidates: list[list[str]] = [[]]
    for arg in rest:
        if arg == "--":
            candidates.append([])
        else:
            candidates[-1].append(arg)
    seeds = seeds_for(seed, 0)
    features = None
    for overrides in candidates:
        experiment = load_experiment(Path(config), [f"seed={seed}", *overrides])
        condition = next(c for c in experiment.conditions.values() if c.actions.type == "options")
        if features is None:  # the laws do not change the features: learn them once
            features, _ = learn_features(
                condition, experiment.registry, experiment.config_dir, seeds["features"]
            )
            if grid:
                print(f"\n{config} seed {seed}: the features' landscape")
                probe = build_world(
                    condition, experiment.registry, experiment.config_dir, seeds["world"]
                )
                landscape(probe, features)
        print(f"\n{config} seed {seed} {' '.join(overrides) or '(as configured)'}:")
        measure(experiment, features, seeds, episodes, why)


if __name__ == "__main__":
    main(sys.argv[1:])
