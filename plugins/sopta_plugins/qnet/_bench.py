"""``sopta bench qnet``: decisions per second of the Q-network learner (40 features, 4 options,
the default 64-64 MLP on the CPU, one torch thread), learning on every decision and acting
greedily.

Baseline, measured in the same run: a straightforward DQN written in torch alone, without the
learner: the same network, replay-buffer size, batch of 32, Huber loss, gradient clipping and
Adam, its buffer in preallocated torch tensors (per decision: one forward pass to act, store the
transition, sample a batch, one gradient step). A ratio near 1 says the learner's own code
(input checks, normalisation, epsilon schedule, bookkeeping) costs little over torch; above 1
the learner is faster than the straightforward version (it keeps its buffer in numpy and
indexes it there). ``greedy()`` is compared with a bare forward pass and argmax. A row without
a baseline gives the learner's rate at torch's default thread count: the reason for
``num_threads: 1``.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import numpy as np

from sopta import State
from sopta.bench import BenchRecord, Rate, measure, ratio_record

from . import QNetConfig

__all__ = ["run_qnet_benchmark"]

_FEATURES, _ACTIONS = 40, 4


def _minimal_torch_dqn(config: QNetConfig, inputs: list[np.ndarray]) -> Callable[[], None]:
    """One decision of a bare torch DQN per input: act, store, sample 32, one Adam step."""
    import torch
    from torch import nn
    from torch.nn import functional

    from ._learner import _mlp

    torch.manual_seed(0)
    online = _mlp(_FEATURES, config.hidden_sizes, _ACTIONS, config.activation)
    target = copy.deepcopy(online).requires_grad_(False)
    optimizer = torch.optim.Adam(online.parameters(), lr=config.lr)
    capacity, batch = config.buffer_size, config.batch_size
    generator = torch.Generator().manual_seed(0)
    x_buf = torch.randn(capacity, _FEATURES, generator=generator)
    next_buf = torch.randn(capacity, _FEATURES, generator=generator)
    action_buf = torch.randint(_ACTIONS, (capacity,), generator=generator)
    reward_buf = torch.zeros(capacity)
    discount_buf = torch.ones(capacity)
    mask_buf = torch.ones(capacity)
    tensors = [torch.from_numpy(x) for x in inputs]
    position = [0]
    previous = [tensors[0]]

    def decide_and_learn(x: torch.Tensor) -> None:
        with torch.no_grad():
            action = int(online(x.unsqueeze(0))[0].argmax())
        i = position[0] % capacity
        x_buf[i], next_buf[i], action_buf[i] = previous[0], x, action
        position[0] += 1
        previous[0] = x
        index = torch.randint(capacity, (batch,), generator=generator)
        with torch.no_grad():
            bootstrap = target(next_buf[index]).max(dim=1).values
            y = reward_buf[index] + mask_buf[index] * discount_buf[index] * bootstrap
        q = online(x_buf[index]).gather(1, action_buf[index].unsqueeze(1)).squeeze(1)
        loss = functional.smooth_l1_loss(q, y)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(online.parameters(), 10.0)
        optimizer.step()

    def run() -> None:
        for x in tensors:
            decide_and_learn(x)

    return run


def _forward_only(config: QNetConfig, inputs: list[np.ndarray]) -> Callable[[], None]:
    import torch

    from ._learner import _mlp

    torch.manual_seed(0)
    online = _mlp(_FEATURES, config.hidden_sizes, _ACTIONS, config.activation)
    tensors = [torch.from_numpy(x).unsqueeze(0) for x in inputs]

    def run() -> None:
        with torch.no_grad():
            for x in tensors:
                int(online(x)[0].argmax())

    return run


def run_qnet_benchmark(quick: bool) -> list[BenchRecord]:
    import torch

    from ._learner import QNetLearner, normalize_features

    count = 20 if quick else 500
    repeats = 3 if quick else 5
    rng = np.random.default_rng(0)
    states = [State(0, -8.0 * rng.random(_FEATURES)) for _ in range(count)]
    inputs = [normalize_features(s.features, "zscore") for s in states]
    default_threads = torch.get_num_threads()

    def learning_rate(num_threads: int) -> tuple[QNetLearner, Rate]:
        config = QNetConfig(learning_starts=32, num_threads=num_threads)
        learner = QNetLearner(_FEATURES, _ACTIONS, config, seed=0)
        learner.begin_episode(states[0])
        for _ in range(40):  # fill past learning_starts: every later step trains
            learner.step(0.0, 1, states[0])

        def learn() -> None:
            for state in states:
                learner.step(0.0, 1, state)

        return learner, measure(learn, count, repeats=repeats)

    try:
        _, many = learning_rate(default_threads)
        learner, one = learning_rate(1)
        torch.set_num_threads(1)
        bare = measure(_minimal_torch_dqn(learner.config, inputs), count, repeats=repeats)
        forward = measure(_forward_only(learner.config, inputs), count, repeats=repeats)
    finally:
        torch.set_num_threads(default_threads)

    def act() -> None:
        for state in states:
            learner.greedy(state)

    torch.set_num_threads(1)
    try:
        greedy = measure(act, count, repeats=repeats)
    finally:
        torch.set_num_threads(default_threads)
    return [
        ratio_record(
            "qnet step() with one gradient step per decision (1 thread)",
            one,
            "decisions/s",
            "minimal torch DQN loop (same MLP, batch, loss, Adam; 1 thread)",
            bare,
        ),
        ratio_record(
            "qnet greedy() (one forward pass, 1 thread)",
            greedy,
            "decisions/s",
            "torch forward pass + argmax alone",
            forward,
        ),
        ratio_record(
            f"qnet step() at torch's default {default_threads} threads",
            many,
            "decisions/s",
        ),
    ]
