"""``sopta.tracking``: the interface of experiment trackers (TensorBoard, MLflow, a lab's own).

A tracker is a component kind (hook ``sopta_trackers``, config ``tracking: [{type: ...}]``):
it follows an experiment while it runs and copies what sopta records into a tool that
researchers already watch. It receives, in this order and always in the process that runs
``sopta run`` (never in a worker):

1. :meth:`Tracker.start_experiment` with an :class:`ExperimentStarted`;
2. per (condition, run), :meth:`Tracker.start_run` with a :class:`RunStarted` (the resolved
   config of the run as flat parameters, the condition's overrides, the feature set), then
   :meth:`Tracker.log_episode` with an :class:`EpisodeLogged` for every training episode as
   its row reaches the episode log, then :meth:`Tracker.end_run` with a :class:`RunFinished`
   (the run's final figures and its artifacts) once the run is committed;
3. :meth:`Tracker.end_experiment` with an :class:`ExperimentFinished` (the summary's figures
   as artifacts), then :meth:`Tracker.close`.

Runs interleave (a pool runs several at once). A run that an interrupted experiment left
unfinished is redone by ``--resume``: its :meth:`Tracker.start_run` comes again with the same
``condition`` and ``run``, and the tracker replaces what it logged of it (one run under that
name, not two). A tracker only reads: what it receives are copies of what the results
directory holds, so it cannot change a number. A tracker that raises is switched off for the
rest of the experiment with one warning; the run and its files go on untouched.

Records are frozen; parameter and metric values are plain ``str``, ``int``, ``float`` or
``bool`` (``None`` never appears: a value the config leaves unset is the string ``"null"``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

__all__ = [
    "Artifact",
    "EpisodeLogged",
    "ExperimentFinished",
    "ExperimentStarted",
    "ParamValue",
    "RunFinished",
    "RunStarted",
    "Tracker",
]

#: a parameter's value as trackers receive it
ParamValue = str | int | float | bool


@dataclass(frozen=True, slots=True)
class Artifact:
    """A file of the results directory worth keeping beside the numbers.

    Attributes:
        path: the file (a PNG for every artifact sopta sends today).
        name: its name in the tracker (``figures/learning_curves.png``, ``causal_map.png``).
        kind: ``"figure"`` (an experiment's figure) or ``"causal_map"`` (a run's picture).
    """

    path: Path
    name: str
    kind: str


@dataclass(frozen=True, slots=True)
class ExperimentStarted:
    """The experiment, before any of its runs is sent.

    Attributes:
        experiment: its name (``name:`` in the config).
        results_dir: the results directory (trackers that write files put them under
            ``results_dir / "tracking"``).
        conditions: every condition, in the config's order.
        runs: runs per condition; episodes: training episodes per run.
        resuming: True when ``sopta run --resume`` finishes an experiment begun before.
    """

    experiment: str
    results_dir: Path
    conditions: tuple[str, ...]
    runs: int
    episodes: int
    resuming: bool


@dataclass(frozen=True, slots=True)
class RunStarted:
    """One (condition, run) of the experiment, sent before its first episode.

    Attributes:
        experiment, condition, run: which run (``name`` is ``"<condition>/run-<run>"``).
        params: the run's resolved config, flattened to dotted keys (``agent.learner.alpha``,
            ``episodes``, ``seed``, ...), with ``condition``, ``run``, ``feature_set`` and
            ``feature_hash`` beside them.
        overrides: what the condition changes of the base agent, flattened to dotted keys
            under ``agent`` (a grid condition's values included); empty for ``default``.
        feature_set: the feature set the run learns over; feature_hash: its identity.
    """

    experiment: str
    condition: str
    run: int
    params: Mapping[str, ParamValue]
    overrides: Mapping[str, ParamValue]
    feature_set: int
    feature_hash: str

    @property
    def name(self) -> str:
        return f"{self.condition}/run-{self.run}"


@dataclass(frozen=True, slots=True)
class EpisodeLogged:
    """One training episode, as its row of ``episodes.csv`` (sent as the row is written).

    Attributes:
        condition, run: whose episode; episode: its index (0-based, the log's ``episode``).
        ret: the episode's return; steps: primitive steps; decisions: options chosen;
        collisions: steps that collided; peeks: lookahead calls (free looks no robot has);
        reached_goal: the episode ended at the goal.
    """

    condition: str
    run: int
    episode: int
    ret: float
    steps: int
    decisions: int
    collisions: int
    peeks: int
    reached_goal: bool


@dataclass(frozen=True, slots=True)
class RunFinished:
    """A run committed to the results directory: its final figures and artifacts.

    Attributes:
        condition, run: which run.
        metrics: the run's final figures by name: ``final_return`` (mean return over the
            evaluation window), and where the run has them ``greedy_return``,
            ``greedy_reached_goal`` (1.0 or 0.0), ``greedy_decisions``, ``greedy_steps``,
            ``greedy_success`` (share of the greedy episodes that reached the goal) and
            ``place_quality.<key>`` (every number of the run's place-quality measure).
        artifacts: the run's causal map picture, when it has a causal map and its world can
            draw.
    """

    condition: str
    run: int
    metrics: Mapping[str, float]
    artifacts: tuple[Artifact, ...] = ()


@dataclass(frozen=True, slots=True)
class ExperimentFinished:
    """The experiment's end: the summary written and its figures drawn.

    Attributes:
        experiment: its name.
        metrics: per condition, its summary's figures (``final_return_mean``, ...).
        artifacts: the figures of ``DIR/figures`` (learning curves, ...).
    """

    experiment: str
    metrics: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    artifacts: tuple[Artifact, ...] = ()


class Tracker(ABC):
    """Follows one experiment: see the module docstring for the order of the calls.

    Every method may raise (a server gone, a full disk): sopta then warns once, calls
    :meth:`close` and sends this tracker nothing more. Methods are called from one thread
    at a time, never from a worker process.
    """

    def start_experiment(self, experiment: ExperimentStarted) -> None:  # noqa: B027
        """The experiment starts (or resumes). Default: nothing."""

    @abstractmethod
    def start_run(self, run: RunStarted) -> None:
        """A run starts; a run with the same condition and run number sent before (an
        interrupted attempt that ``--resume`` redoes) is replaced, not kept beside it."""

    @abstractmethod
    def log_episode(self, episode: EpisodeLogged) -> None:
        """One training episode of a started run."""

    @abstractmethod
    def end_run(self, run: RunFinished) -> None:
        """A started run is complete."""

    def end_experiment(self, experiment: ExperimentFinished) -> None:  # noqa: B027
        """Every run is complete and the figures are drawn. Default: nothing."""

    def close(self) -> None:  # noqa: B027
        """Release what the tracker holds (files, connections). Default: nothing."""
