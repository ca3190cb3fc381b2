"""``sopta bench hill_climbing``: what a hill-climbing decision and a whole climb cost.

1. The gradient step alone (4 lookahead scans of 180 readings against one prototype), numba
   kernel vs the numpy reference (the baseline, measured in the same run).
2. On the paper's T-maze (when the ``laser_maze`` world, the ``gng`` learner and the
   ``random_walk`` explorer are installed; they are built through the registry): a GNG of 40
   units is trained on a random walk whose transitions also fit ``learned_hill_climbing``; then

   * decisions/s: one climbing decision from a sensation -- the learned prediction against
     lookahead (4 ``peek`` scans through the world plus the gradient kernel);
   * climbs/s: whole climbs from random free poses to convergence, world steps included --
     learned against lookahead (the same start poses), and sampled (moving there and back)
     against lookahead.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping

import numpy as np

import sopta
from sopta import OptionContext, TransitionRecorder
from sopta.bench import BenchRecord, Rate, measure, ratio_record

from ._laws import HillClimbing, _climb_direction, activation_gradients
from ._learned import LearnedHillClimbing

__all__ = ["run_hill_climbing_benchmark"]

#: the paper's GNG (configs/paper.yaml)
_GNG = {
    "type": "gng",
    "eps_b": 0.05,
    "eps_n": 0.0006,
    "insertion_interval": 200,
    "max_edge_age": 100,
    "max_nodes": 40,
}


def run_hill_climbing_benchmark(quick: bool) -> list[BenchRecord]:
    return [_kernel_record(quick), *_tmaze_records(quick)]


def _kernel_record(quick: bool) -> BenchRecord:
    rng = np.random.default_rng(0)
    batch = 200 if quick else 2000
    rows = [rng.random((5, 180)) * 8.0 for _ in range(batch)]
    prototype = rng.random(180) * 8.0

    def fast() -> None:
        for r in rows:
            _climb_direction(r, prototype)

    def reference() -> None:
        for r in rows:
            gradients = activation_gradients(r, prototype)
            best = int(np.argmax(gradients))
            float(gradients[best])

    repeats = 3 if quick else 5
    return ratio_record(
        "hill-climbing gradients, 4 actions x 180 readings (numba)",
        measure(fast, batch, repeats=repeats),
        "evaluations/s",
        "numpy reference",
        measure(reference, batch, repeats=repeats),
    )


def _build(
    registry: sopta.Registry, kind: str, config: Mapping[str, object], **ctx: object
) -> object:
    model = registry.get(kind, str(config["type"])).spec.config_model.model_validate(config)
    return registry.build(kind, model, sopta.BuildContext(**ctx))  # type: ignore[arg-type]


def _tmaze_records(quick: bool) -> list[BenchRecord]:
    registry = sopta.get_registry()
    needed = (("world", "laser_maze"), ("feature_learner", "gng"), ("explorer", "random_walk"))
    if any(name not in registry.components(kind) for kind, name in needed):
        return []
    world = _build(registry, "world", {"type": "laser_maze", "map": "tmaze"}, seed=0)
    assert isinstance(world, sopta.World)
    features = _build(
        registry, "feature_learner", _GNG, seed=0, observation_size=world.observation_size
    )
    walk = {"type": "random_walk", "steps": 10_000 if quick else 50_000, "min_coverage": 0.0}
    explorer = _build(registry, "explorer", walk, seed=0)
    assert isinstance(features, sopta.FeatureLearner) and isinstance(explorer, sopta.Explorer)
    recorder = TransitionRecorder()
    explorer.explore(recorder.wrap(world), features, np.random.default_rng(0))
    learned = LearnedHillClimbing()
    learned.fit(recorder.transitions(), features, np.random.default_rng(0))
    lookahead = HillClimbing()
    repeats = 3 if quick else 5

    # -- one decision from a sensation --------------------------------------------------------
    rng = np.random.default_rng(1)
    poses = [world.sample_free_pose(rng) for _ in range(50 if quick else 200)]
    observations = [world.place(pose) for pose in poses]
    units = [features.winner(x) for x in observations]
    prototypes = features.prototypes
    n_actions = world.n_actions
    rows = np.empty((n_actions + 1, features.dim))

    def decide_by_lookahead() -> None:
        for a in range(n_actions):
            rows[a] = world.peek(a)
        rows[n_actions] = world_observation[0]
        _climb_direction(rows, prototypes[world_unit[0]])

    def decide_by_prediction() -> None:
        int(np.argmax(learned.predictor.gains(world_observation[0], world_unit[0], prototypes)))

    world_observation = [observations[0]]
    world_unit = [units[0]]

    def decision_rate(decide: Callable[[], None]) -> Rate:
        """Decisions/s over the poses; placing the robot at each pose is not timed."""
        samples = []
        for _ in range(repeats):
            elapsed = 0.0
            for pose, x, unit in zip(poses, observations, units, strict=True):
                world.place(pose)
                world_observation[0], world_unit[0] = x, unit
                decide()  # warm
                start = time.perf_counter()
                for _ in range(5):
                    decide()
                elapsed += time.perf_counter() - start
            samples.append(5 * len(poses) / elapsed)
        return Rate.of(samples)

    records = [
        ratio_record(
            "T-maze: one climbing decision, learned prediction (ridge, no peek)",
            decision_rate(decide_by_prediction),
            "decisions/s",
            "lookahead (4 peeks + numba gradients)",
            decision_rate(decide_by_lookahead),
        )
    ]

    # -- whole climbs, world steps included -------------------------------------------------
    starts = 30 if quick else 200

    def climbs(law: sopta.ControlLaw) -> None:
        episode_rng = np.random.default_rng(2)  # the same start poses for every law
        for _ in range(starts):
            observation = world.reset(episode_rng, random_start=True)
            ctx = OptionContext(world, features, 1.0, observation)
            ctx.begin_option()
            law.run(ctx, 0)

    lookahead_rate = measure(lambda: climbs(lookahead), starts, repeats=repeats)
    records.append(
        ratio_record(
            "T-maze: whole climbs from random poses, learned_hill_climbing",
            measure(lambda: climbs(learned), starts, repeats=repeats),
            "climbs/s",
            "hill_climbing (lookahead)",
            lookahead_rate,
        )
    )
    records.append(
        ratio_record(
            "T-maze: whole climbs from random poses, hill_climbing mode sampled",
            measure(lambda: climbs(HillClimbing(mode="sampled")), starts, repeats=repeats),
            "climbs/s",
            "hill_climbing (lookahead)",
            lookahead_rate,
        )
    )
    return records
