"""How well do odometry places tell the basins of a view apart? A diagnostic of issue 23
(docs/places.md, "Places from views and odometry").

Reads the features (and fitted control laws) of one run of a finished experiment, runs
``EPISODES`` episodes of random options from the world's start (as the place exploration
does) and another ``EPISODES`` as held-out episodes, fits the ``odometry`` place model on the
first with each parameter setting given, and on the held-out episodes reports

* the drift of the raw and of the re-anchored odometry from the simulator's pose (a privilege
  of this diagnostic) at the distinctive states, median and 90th percentile;
* the position and heading spread of the true end poses per place (median over places
  reached at least 5 times), against the same per view;
* the share of executions to the most frequent next place of their (place, option).

    python tools/odometry_places_diag.py CONFIG RESULTS_DIR CONDITION RUN EPISODES [--noise=T,R]
        [key=value ...] [-- key=value ...]

Each ``--``-separated group of key=value pairs sets the odometry model's parameters.
``--noise=T,R`` runs the episodes on a motor with that error (``agent.world.motion_noise``)
over the same features and control laws.
"""

from __future__ import annotations

import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sopta import ViewEpisode
from sopta._config.models import load_experiment
from sopta._experiment.assembly import build_agent, seeds_for
from sopta._experiment.jobs import feature_hash, load_features, load_fitted_laws
from sopta._experiment.store import ResultsStore
from sopta._runtime.options import OptionContext
from sopta_plugins.odometry_places import OdometryPlaces
from sopta_plugins.odometry_places._kernels import compose, invert


def explore(agent: Any, rng: np.random.Generator, episodes: int) -> tuple[list[Any], list[Any]]:
    """Random-option episodes as ``explore_views`` runs them, with the true poses beside."""
    world, options = agent.world, agent.options
    found, poses = [], []
    for _ in range(episodes):
        ctx = OptionContext(world, agent.features, 1.0, world.reset(rng))
        start = invert(world.pose.copy())  # the true pose in the odometry's frame
        views, chosen, odometry, truth = [ctx.winner], [], [ctx.odometry], [np.zeros(3)]
        while not ctx.done:
            action = int(rng.integers(len(options)))
            ctx.begin_option()
            options[action].execute(ctx)
            views.append(ctx.winner)
            chosen.append(action)
            odometry.append(ctx.odometry)
            truth.append(compose(start, world.pose.copy()))
        n = len(chosen)
        found.append(
            ViewEpisode(
                views=np.array(views),
                options=np.array(chosen, dtype=np.int64),
                steps=np.ones(n, dtype=np.int64),
                observations=np.zeros((n + 1, 0)),
                odometry=np.stack(odometry),
            )
        )
        poses.append(np.stack(truth))
    return found, poses


def spreads(keys: np.ndarray, poses: np.ndarray, min_count: int = 5) -> tuple[float, float]:
    groups: dict[int, list[int]] = defaultdict(list)
    for i, k in enumerate(keys.tolist()):
        groups[k].append(i)
    pos, head = [], []
    for members in groups.values():
        if len(members) < min_count:
            continue
        p = poses[members]
        pos.append(float(np.sqrt(p[:, 0].var() + p[:, 1].var())))
        r = float(np.hypot(np.cos(p[:, 2]).mean(), np.sin(p[:, 2]).mean()))
        head.append(float(np.degrees(np.sqrt(-2 * np.log(min(max(r, 1e-12), 1.0))))))
    return float(np.median(pos)), float(np.median(head))


def top_next(places: list[np.ndarray], episodes: list[ViewEpisode]) -> float:
    counts: dict[tuple[int, int], dict[int, int]] = defaultdict(lambda: defaultdict(int))
    for p, e in zip(places, episodes, strict=True):
        for i, o in enumerate(e.options.tolist()):
            counts[(int(p[i]), o)][int(p[i + 1])] += 1
    total = sum(sum(c.values()) for c in counts.values())
    return sum(max(c.values()) for c in counts.values()) / max(total, 1)


def main(argv: list[str]) -> None:
    config_path, out, condition, run, episodes, *rest = argv
    noise = [a for a in rest if a.startswith("--noise=")]
    rest = [a for a in rest if not a.startswith("--noise=")]
    store = ResultsStore(Path(out))
    seed = int(yaml.safe_load((Path(out) / "config.yaml").read_text())["seed"])
    experiment = load_experiment(Path(config_path), [f"seed={seed}"])
    agent_config = experiment.conditions[condition]
    job_agent = agent_config.model_dump(mode="json")
    registry = experiment.registry
    fhash = feature_hash(job_agent)
    seeds = seeds_for(seed, int(run))
    features = load_features(registry, agent_config, store.feature_file(fhash, int(run)))
    world_config = agent_config
    if noise:  # the same features and laws, the place exploration on a motor of another error
        translation, rotation = (float(x) for x in noise[-1].split("=", 1)[1].split(","))
        changed = load_experiment(
            Path(config_path),
            [
                f"seed={seed}",
                f"agent.world.motion_noise={{translation: {translation}, rotation: {rotation}}}",
            ],
        )
        world_config = changed.conditions[condition]
        print(f"motion noise: translation {translation}, rotation {rotation}")
    agent = build_agent(
        world_config, registry, features, config_dir=experiment.config_dir, seeds=seeds
    )
    load_fitted_laws(store, job_agent, fhash, int(run), agent.options, condition)
    rng = np.random.default_rng([seeds["places"], 7])
    n = int(episodes)
    fit_eps, _ = explore(agent, rng, n)
    held, truth = explore(agent, rng, n)
    views = np.concatenate([e.views for e in held])
    true = np.concatenate(truth)
    raw = np.concatenate([e.odometry for e in held])
    err = np.hypot(*(raw[:, :2] - true[:, :2]).T)
    print(f"held-out: {len(held)} episodes, {len(views)} distinctive states")
    print(f"  raw odometry error: median {np.median(err):.2f} m, p90 {np.quantile(err, 0.9):.2f} m")
    ps, hs = spreads(views, true)
    share = top_next([e.views for e in held], held)
    print(f"  per view: {ps:.2f} m / {hs:.0f} deg; top next {share:.0%}")
    groups: list[list[str]] = [[]]
    for a in rest:
        if a == "--":
            groups.append([])
        else:
            groups[-1].append(a)
    for group in groups:
        kwargs = {k: yaml.safe_load(v) for k, v in (a.split("=", 1) for a in group)}
        model = OdometryPlaces(features.max_units, len(agent.options), **kwargs)
        report = model.fit(fit_eps, np.random.default_rng(0))
        places, corrected = [], []
        for e in held:
            p = [model.reset(int(e.views[0]), np.zeros(0), e.odometry[0])]
            c = [compose(model.offset, e.odometry[0])]
            for i, o in enumerate(e.options.tolist()):
                c.append(compose(model.offset, e.odometry[i + 1]))
                p.append(model.step(o, int(e.views[i + 1]), np.zeros(0), e.odometry[i + 1]))
            places.append(np.array(p))
            corrected.append(np.stack(c))
        cor = np.concatenate(corrected)
        cerr = np.hypot(*(cor[:, :2] - true[:, :2]).T)
        ps, hs = spreads(np.concatenate(places), true)
        print(
            f"{' '.join(group) or '(defaults)'}: {report['places']} places, "
            f"{report['views_split']} views split; corrected odometry error median "
            f"{np.median(cerr):.2f} m p90 {np.quantile(cerr, 0.9):.2f} m; per place {ps:.2f} m / "
            f"{hs:.0f} deg; top next {top_next(places, held):.0%}"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
