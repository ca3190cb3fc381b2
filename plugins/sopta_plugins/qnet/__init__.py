"""Built-in sopta plugin: ``qnet``, a torch Q-network over the feature activation vector.

A function-approximation alternative to the paper's tabular learner: instead of the winner's
index, the network sees every unit's activation. torch is imported only when the factory is
called, so this module (and ``sopta plugins``) works without torch installed. See
docs/learning.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field, model_validator

import sopta
from sopta import (
    BenchmarkSpec,
    BuildContext,
    ComponentConfig,
    ComponentSpec,
    ConfigError,
    PluginError,
)

if TYPE_CHECKING:
    from ._learner import QNetLearner

__all__ = ["QNetConfig", "build_qnet"]

#: the largest replay buffer and hidden layer a config may ask for
MAX_BUFFER = 1_000_000
MAX_WIDTH = 4096


class QNetConfig(ComponentConfig):
    """Config of the ``qnet`` learner (DQN-style, with SMDP targets)."""

    type: Literal["qnet"] = "qnet"
    hidden_sizes: tuple[Annotated[int, Field(ge=1, le=MAX_WIDTH)], ...] = Field(
        (64, 64),
        max_length=16,
        description="widths of the hidden layers of the MLP (empty: linear; at most 16 layers "
        f"of at most {MAX_WIDTH} units)",
    )
    activation: Literal["relu", "tanh"] = Field("relu", description="hidden-layer nonlinearity")
    normalization: Literal["zscore", "scale", "none"] = Field(
        "zscore",
        description="input normalisation: zscore (per vector: subtract its mean, divide by its "
        "std), scale (divide by feature_scale) or none",
    )
    feature_scale: float = Field(
        1.0, gt=0.0, description="divisor of the activations when normalization is 'scale'"
    )
    reward_scale: float = Field(
        1.0, gt=0.0, description="rewards are multiplied by this before learning"
    )
    gamma: float = Field(1.0, ge=0.0, le=1.0, description="discount per primitive step")
    lr: float = Field(1e-3, gt=0.0, description="Adam learning rate")
    batch_size: int = Field(32, ge=1, le=65_536, description="transitions per gradient step")
    buffer_size: int = Field(
        10_000,
        ge=1,
        le=MAX_BUFFER,
        # bounded at validation: the buffer is allocated whole when the task starts, after the
        # features were learned (10**12 transitions would be tens of TiB)
        description=f"capacity of the replay buffer (at most {MAX_BUFFER:_} transitions)",
    )
    learning_starts: int = Field(
        100, ge=1, description="transitions stored before the first gradient step"
    )
    train_every: int = Field(1, ge=1, description="decisions between gradient phases")
    gradient_steps: int = Field(1, ge=1, le=10_000, description="gradient steps per gradient phase")
    target_update: Literal["periodic", "polyak"] = Field(
        "periodic", description="hard copy every target_period steps, or polyak averaging"
    )
    target_period: int = Field(
        250, ge=1, description="gradient steps between hard target-network copies"
    )
    tau: float = Field(
        0.01, gt=0.0, le=1.0, description="polyak rate: target <- tau*online + (1-tau)*target"
    )
    double_q: bool = Field(
        False, description="double DQN: the online network picks a', the target values it"
    )
    loss: Literal["huber", "mse"] = Field("huber", description="TD loss")
    max_grad_norm: float | None = Field(
        10.0, gt=0.0, description="clip the gradient norm to this (null: no clipping)"
    )
    epsilon: float = Field(0.1, ge=0.0, le=1.0, description="epsilon-greedy exploration rate")
    epsilon_decay: float = Field(
        1.0, gt=0.0, le=1.0, description="epsilon is multiplied by this after every episode"
    )
    epsilon_min: float = Field(
        0.0, ge=0.0, le=1.0, description="lower bound of the epsilon schedule"
    )
    bootstrap_on_truncation: bool = Field(
        False,
        description="bootstrap when the episode is cut by the step cap (default: treat the cut "
        "like the end of the task, as sarsa_lambda does)",
    )
    device: str = Field("cpu", description="torch device, e.g. cpu or cuda")
    num_threads: int | None = Field(
        1,
        ge=1,
        description="torch.set_num_threads for this process when the learner is built (null: "
        "leave torch's setting); small networks are fastest on one thread, and parallel runs "
        "already use one process per core",
    )

    @model_validator(mode="after")
    def _consistent(self) -> QNetConfig:
        if self.epsilon_min > self.epsilon:
            raise ValueError(f"epsilon_min {self.epsilon_min} exceeds epsilon {self.epsilon}")
        if self.batch_size > self.buffer_size:
            raise ValueError(f"batch_size {self.batch_size} exceeds buffer_size {self.buffer_size}")
        return self


def build_qnet(config: QNetConfig, ctx: BuildContext) -> QNetLearner:
    """Factory: imports torch now (not when the plugin loads)."""
    if ctx.n_features is None or ctx.n_actions is None:
        raise ConfigError(
            "qnet needs the feature vector length and the number of actions "
            f"(BuildContext.n_features and .n_actions), got {ctx.n_features} and {ctx.n_actions}"
        )
    try:
        from ._learner import QNetLearner
    except ImportError as exc:
        raise PluginError(
            f"the qnet learner needs torch ({exc}); install it with pip install 'sopta[qnet]'"
        ) from None
    return QNetLearner(ctx.n_features, ctx.n_actions, config, seed=ctx.seed)


@sopta.hookimpl
def sopta_learners() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="qnet",
            factory=build_qnet,
            config_model=QNetConfig,
            description="torch Q-network over the activation vector (replay, target network, "
            "SMDP targets)",
        )
    ]


@sopta.hookimpl
def sopta_benchmarks() -> list[BenchmarkSpec]:
    from ._bench import run_qnet_benchmark

    return [
        BenchmarkSpec(
            name="qnet",
            run=run_qnet_benchmark,
            description="Q-network learner decisions/s (learning and greedy), CPU",
        )
    ]
