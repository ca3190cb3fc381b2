"""The TensorBoard tracker: one event file per run, written with TensorBoard's own writer."""

from __future__ import annotations

import shutil
import struct
import time
from pathlib import Path
from typing import TYPE_CHECKING

from tensorboard.compat.proto.event_pb2 import Event
from tensorboard.compat.proto.summary_pb2 import Summary, SummaryMetadata
from tensorboard.plugins.hparams import api_pb2, plugin_data_pb2
from tensorboard.summary.writer.event_file_writer import EventFileWriter

from sopta.tracking import (
    Artifact,
    EpisodeLogged,
    ExperimentFinished,
    ExperimentStarted,
    ParamValue,
    RunFinished,
    RunStarted,
    Tracker,
)

if TYPE_CHECKING:
    from . import TensorBoardConfig

__all__ = ["EPISODE_TAGS", "FINAL_PREFIX", "TensorBoardTracker"]

#: the scalars of every episode: tag -> field of EpisodeLogged
EPISODE_TAGS = {
    "episode/return": "ret",
    "episode/steps": "steps",
    "episode/decisions": "decisions",
    "episode/collisions": "collisions",
    "episode/peeks": "peeks",
    "episode/reached_goal": "reached_goal",
}
#: a run's final figures are the scalars ``final/<metric>``; the hparams' metrics
FINAL_PREFIX = "final/"
#: the metrics the HPARAMS tab shows beside every run's parameters (those a run may lack are
#: left empty there)
HPARAM_METRICS = (
    "final_return",
    "greedy_return",
    "greedy_reached_goal",
    "greedy_decisions",
    "greedy_steps",
    "greedy_success",
)
#: the run that holds the experiment's own figures
EXPERIMENT_RUN = "experiment"

# the hparams plugin's tags and version (tensorboard/plugins/hparams/metadata.py)
_HPARAMS = "hparams"
_EXPERIMENT_TAG = "_hparams_/experiment"
_SESSION_START_TAG = "_hparams_/session_start_info"
_SESSION_END_TAG = "_hparams_/session_end_info"


class TensorBoardTracker(Tracker):
    """Writes ``<log_dir>/<condition>/run-<r>/events.out.tfevents.*`` per run."""

    def __init__(self, config: TensorBoardConfig) -> None:
        self.config = config
        self.root: Path | None = None
        self.episodes = 0
        self._writers: dict[tuple[str, int], EventFileWriter] = {}

    # -- the Tracker interface -------------------------------------------------------------
    def start_experiment(self, experiment: ExperimentStarted) -> None:
        log_dir = self.config.log_dir
        if log_dir is None:
            self.root = experiment.results_dir / "tracking" / "tensorboard"
        else:
            path = Path(log_dir).expanduser()
            self.root = path if path.is_absolute() else experiment.results_dir / path
        self.root.mkdir(parents=True, exist_ok=True)
        self.episodes = experiment.episodes

    def start_run(self, run: RunStarted) -> None:
        directory = self.run_dir(run.condition, run.run)
        old = self._writers.pop((run.condition, run.run), None)
        if old is not None:
            old.close()
        # a run redone by --resume replaces what its interrupted attempt wrote: one run of
        # that name in TensorBoard, not two files of overlapping steps
        if directory.exists():
            shutil.rmtree(directory)
        directory.mkdir(parents=True)
        writer = EventFileWriter(str(directory), flush_secs=self.config.flush_s)
        self._writers[(run.condition, run.run)] = writer
        params = {**run.params, **{f"override.{k}": v for k, v in run.overrides.items()}}
        experiment, start = _hparams(params, [FINAL_PREFIX + m for m in HPARAM_METRICS])
        for summary in (experiment, start):
            writer.add_event(Event(wall_time=time.time(), step=0, summary=summary))
        writer.flush()

    def log_episode(self, episode: EpisodeLogged) -> None:
        writer = self._writers[(episode.condition, episode.run)]
        values = [
            Summary.Value(tag=tag, simple_value=float(getattr(episode, name)))
            for tag, name in EPISODE_TAGS.items()
        ]
        writer.add_event(
            Event(wall_time=time.time(), step=episode.episode, summary=Summary(value=values))
        )

    def end_run(self, run: RunFinished) -> None:
        writer = self._writers.pop((run.condition, run.run))
        values = [
            Summary.Value(tag=FINAL_PREFIX + name, simple_value=float(value))
            for name, value in run.metrics.items()
        ]
        if self.config.images:
            values += [_image(a) for a in run.artifacts if a.path.suffix == ".png"]
        step = max(self.episodes - 1, 0)
        writer.add_event(Event(wall_time=time.time(), step=step, summary=Summary(value=values)))
        writer.add_event(Event(wall_time=time.time(), step=step, summary=_session_end()))
        writer.close()

    def end_experiment(self, experiment: ExperimentFinished) -> None:
        if self.root is None:
            return
        values = [
            Summary.Value(tag=f"summary/{condition}/{name}", simple_value=float(value))
            for condition, metrics in experiment.metrics.items()
            for name, value in metrics.items()
        ]
        if self.config.images:
            values += [_image(a) for a in experiment.artifacts if a.path.suffix == ".png"]
        if not values:
            return
        directory = self.root / EXPERIMENT_RUN
        if directory.exists():  # a resumed experiment's end replaces the one before
            shutil.rmtree(directory)
        writer = EventFileWriter(str(directory), flush_secs=self.config.flush_s)
        writer.add_event(Event(wall_time=time.time(), step=0, summary=Summary(value=values)))
        writer.close()

    def close(self) -> None:
        writers, self._writers = list(self._writers.values()), {}
        for writer in writers:
            writer.close()

    # -- where -------------------------------------------------------------------------------
    def run_dir(self, condition: str, run: int) -> Path:
        if self.root is None:
            raise RuntimeError("the tensorboard tracker got a run before the experiment")
        return self.root / condition / f"run-{run}"


def _hparams(params: dict[str, ParamValue], metrics: list[str]) -> tuple[Summary, Summary]:
    """The hparams plugin's experiment and session-start summaries of one run (what
    ``torch.utils.tensorboard.summary.hparams`` writes, from TensorBoard's own protos)."""
    start = plugin_data_pb2.SessionStartInfo()
    infos = []
    for key, value in params.items():
        if isinstance(value, bool):
            start.hparams[key].bool_value = value
            kind = api_pb2.DATA_TYPE_BOOL
        elif isinstance(value, (int, float)):
            start.hparams[key].number_value = float(value)
            kind = api_pb2.DATA_TYPE_FLOAT64
        else:
            start.hparams[key].string_value = str(value)
            kind = api_pb2.DATA_TYPE_STRING
        infos.append(api_pb2.HParamInfo(name=key, type=kind))
    experiment = api_pb2.Experiment(
        hparam_infos=infos,
        metric_infos=[api_pb2.MetricInfo(name=api_pb2.MetricName(tag=m)) for m in metrics],
    )
    return (
        _plugin_summary(_EXPERIMENT_TAG, plugin_data_pb2.HParamsPluginData(experiment=experiment)),
        _plugin_summary(
            _SESSION_START_TAG, plugin_data_pb2.HParamsPluginData(session_start_info=start)
        ),
    )


def _session_end() -> Summary:
    end = plugin_data_pb2.SessionEndInfo(status=api_pb2.STATUS_SUCCESS)
    return _plugin_summary(
        _SESSION_END_TAG, plugin_data_pb2.HParamsPluginData(session_end_info=end)
    )


def _plugin_summary(tag: str, data: plugin_data_pb2.HParamsPluginData) -> Summary:
    data.version = 0
    metadata = SummaryMetadata(
        plugin_data=SummaryMetadata.PluginData(
            plugin_name=_HPARAMS, content=data.SerializeToString()
        )
    )
    return Summary(value=[Summary.Value(tag=tag, metadata=metadata)])


def _image(artifact: Artifact) -> Summary.Value:
    """A PNG as an image summary (its size from the PNG header)."""
    data = artifact.path.read_bytes()
    width, height = struct.unpack(">II", data[16:24])  # IHDR: width, height
    image = Summary.Image(height=height, width=width, colorspace=4, encoded_image_string=data)
    return Summary.Value(tag=artifact.name.removesuffix(".png"), image=image)
