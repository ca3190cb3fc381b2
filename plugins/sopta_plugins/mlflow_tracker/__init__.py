"""Built-in sopta plugin: the ``mlflow`` tracker, every run of an experiment in MLflow.

``tracking: [{type: mlflow}]`` logs one MLflow experiment per sopta experiment (its name, or
``experiment_name``), one MLflow run per condition (the parent) and, nested under it, one per
(condition, run), named ``<condition>/run-<r>``: the run's resolved config and the condition's
overrides as params, every training episode's return, steps, decisions, collisions, peeks and
goal flag as metrics at step = episode (sent in batches as the episodes are logged), the
run's final figures at its end and its causal map picture as an artifact; the parents get the
summary's figures and the experiment's figures. The tracking URI is ``tracking_uri``, else
``MLFLOW_TRACKING_URI``, else a local SQLite store in ``DIR/tracking/mlflow.db`` (artifacts in
``DIR/tracking/mlflow-artifacts``). Runs are found again by tags (``sopta/results_dir``,
``sopta/condition``, ``sopta/run``): a run that ``--resume`` redoes replaces the one its
interrupted attempt logged. Needs the ``mlflow`` package (the ``mlflow`` extra), imported only
when the tracker is built. See docs/tracking.md.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

import sopta
from sopta import BuildContext, ComponentConfig, ComponentSpec, PluginError

__all__ = ["MlflowConfig", "build_mlflow"]


class MlflowConfig(ComponentConfig):
    """Config of the ``mlflow`` tracker."""

    type: Literal["mlflow"] = "mlflow"
    tracking_uri: str | None = Field(
        None,
        description="where the runs go (http://host:port, sqlite:///path.db, file:///dir); "
        "null: MLFLOW_TRACKING_URI, else sqlite in DIR/tracking/mlflow.db",
    )
    experiment_name: str | None = Field(
        None, min_length=1, description="the MLflow experiment; null: the sopta experiment's name"
    )
    flush_s: float = Field(
        2.0,
        gt=0.0,
        le=3600.0,
        description="seconds between batches of episode metrics (how far MLflow lags)",
    )
    max_retries: int = Field(
        3,
        ge=0,
        le=20,
        description="HTTP retries of each request to a tracking server "
        "(MLFLOW_HTTP_REQUEST_MAX_RETRIES while this tracker sends)",
    )
    timeout_s: int = Field(
        30,
        ge=1,
        le=3600,
        description="seconds before a request to a tracking server times out "
        "(MLFLOW_HTTP_REQUEST_TIMEOUT while this tracker sends)",
    )


def build_mlflow(config: MlflowConfig, ctx: BuildContext) -> sopta.tracking.Tracker:
    """Factory: imports mlflow now (not when the plugin loads)."""
    try:
        from ._tracker import MlflowTracker
    except ImportError as exc:
        raise PluginError(
            f"the mlflow tracker needs the mlflow package ({exc}); install it with "
            "pip install 'sopta[mlflow]'"
        ) from None
    return MlflowTracker(config)


@sopta.hookimpl
def sopta_trackers() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="mlflow",
            factory=build_mlflow,
            config_model=MlflowConfig,
            description="MLflow: a parent run per condition, a nested run per (condition, "
            "run) with params, episode metrics, final figures and artifacts",
        )
    ]
