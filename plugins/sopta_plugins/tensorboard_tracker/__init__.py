"""Built-in sopta plugin: the ``tensorboard`` tracker, TensorBoard event files of every run.

``tracking: [{type: tensorboard}]`` writes one event file per run under
``DIR/tracking/tensorboard/<condition>/run-<r>/`` (``log_dir`` moves them): every training
episode's return, steps, decisions, collisions, peeks and goal flag as scalars at step =
episode, the run's config as TensorBoard hparams (the HPARAMS tab filters runs by parameter),
its final figures at its end, and its causal map picture as an image; the experiment's figures
go to the run ``experiment``. ``tensorboard --logdir DIR/tracking/tensorboard`` follows a
sweep while it runs. The files are written with TensorBoard's own event writer and protocol
buffers (the ``tensorboard`` package, the ``tensorboard`` extra), imported only when the
tracker is built. See docs/tracking.md.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

import sopta
from sopta import BuildContext, ComponentConfig, ComponentSpec, PluginError

__all__ = ["TensorBoardConfig", "build_tensorboard"]


class TensorBoardConfig(ComponentConfig):
    """Config of the ``tensorboard`` tracker."""

    type: Literal["tensorboard"] = "tensorboard"
    log_dir: str | None = Field(
        None,
        description="where the event files go; relative paths resolve against the results "
        "directory; null: DIR/tracking/tensorboard",
    )
    flush_s: float = Field(
        2.0,
        gt=0.0,
        le=3600.0,
        description="seconds between flushes of a run's event file (how far TensorBoard lags)",
    )
    images: bool = Field(
        True, description="also write the causal map pictures and the figures as images"
    )


def build_tensorboard(config: TensorBoardConfig, ctx: BuildContext) -> sopta.tracking.Tracker:
    """Factory: imports tensorboard now (not when the plugin loads)."""
    try:
        from ._tracker import TensorBoardTracker
    except ImportError as exc:
        raise PluginError(
            f"the tensorboard tracker needs the tensorboard package ({exc}); install it with "
            "pip install 'sopta[tensorboard]'"
        ) from None
    return TensorBoardTracker(config)


@sopta.hookimpl
def sopta_trackers() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="tensorboard",
            factory=build_tensorboard,
            config_model=TensorBoardConfig,
            description="TensorBoard event files per run: episode scalars, hparams, final "
            "figures, causal map images",
        )
    ]
