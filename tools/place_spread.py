"""Where do options end in one view? A diagnostic of issue 16 (docs/places.md).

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

    python tools/place_spread.py configs/sopta.yaml [seed] [episodes]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from sopta._config.models import load_experiment
from sopta._experiment.assembly import build_agent, learn_features, seeds_for
from sopta._runtime.options import OptionContext


def spread(points: np.ndarray) -> float:
    return float(np.sqrt(points[:, 0].var() + points[:, 1].var()))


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


def main(config: str, seed: int = 100, episodes: int = 100) -> None:
    experiment = load_experiment(Path(config), [f"seed={seed}"])
    condition = next(c for c in experiment.conditions.values() if c.actions.type == "options")
    registry = experiment.registry
    seeds = seeds_for(seed, 0)
    features, _ = learn_features(condition, registry, experiment.config_dir, seeds["features"])
    agent = build_agent(
        condition, registry, features, config_dir=experiment.config_dir, seeds=seeds
    )
    rng = np.random.default_rng(seeds["places"])
    rows = []  # previous view, option, view, x, y, hill-climbing steps
    for _ in range(episodes):
        ctx = OptionContext(agent.world, features, 1.0, agent.world.reset(rng))
        while not ctx.done:
            option = int(rng.integers(len(agent.options)))
            ctx.begin_option()
            before = ctx.winner
            agent.options[option].execute(ctx)
            if ctx.done:
                break
            x, y, _ = agent.world.pose.tolist()
            rows.append((before, option, ctx.winner, x, y))
    data = np.array(rows)
    views = data[:, 2].astype(int)
    k_rng = np.random.default_rng(0)
    whole, context, k2, k3 = [], [], [], []
    for v in np.unique(views):
        here = data[views == v]
        if len(here) < 10:
            continue
        points = here[:, 3:5]
        whole.append(spread(points))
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
    print(
        f"{config} seed {seed}: {len(data)} executions over {episodes} episodes, "
        f"{len(whole)} views reached at least 10 times"
    )
    print(f"median spread of the end positions in one view:               {np.median(whole):.2f} m")
    print(
        f"  within one (previous view, option, view) context (>= 5 times): {np.median(context):.2f} m"
    )
    print(f"  within k-means clusters, k = 2:                              {np.median(k2):.2f} m")
    print(f"  within k-means clusters, k = 3:                              {np.median(k3):.2f} m")


if __name__ == "__main__":
    main(sys.argv[1], *(int(a) for a in sys.argv[2:]))
