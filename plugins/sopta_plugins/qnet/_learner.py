"""A Q-network learner over options: DQN with SMDP targets (imports torch).

Per decision the learner stores the transition ``(x, a, R, gamma^k, x', m)`` (``x`` the
normalised activation vector, ``R`` the option's discounted reward times ``reward_scale``,
``k`` its duration, ``m = 0`` at the end of the task, else 1) in a replay buffer and, every
``train_every`` decisions once ``learning_starts`` transitions are stored, takes
``gradient_steps`` Adam steps on a minibatch of the loss between ``Q(x, a)`` and the target

    y = R + m * gamma^k * max_a' Q_target(x', a')              (DQN)
    y = R + m * gamma^k * Q_target(x', argmax_a' Q(x', a'))    (double_q)

The target network is a hard copy every ``target_period`` gradient steps, or follows the online
network by polyak averaging ``theta_t <- tau theta + (1 - tau) theta_t`` after every step.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional

from sopta import FloatArray, Learner, SoptaError, State, load_state, save_state, state_int

from . import QNetConfig

__all__ = ["QNetLearner", "normalize_features"]

_SEED_TAG = 0x9E7
_BUFFER_KEYS = ("x", "action", "reward", "discount", "x_next", "mask")


def normalize_features(activations: FloatArray, mode: str, scale: float = 1.0) -> np.ndarray:
    """The network's input (float32) from an activation vector ``a_i = -||x - w_i||``.

    * ``zscore``: ``(a - mean(a)) / std(a)`` over the vector's own entries. Distances between
      scans are metres-scale (~1-20); this removes their scale and offset, so the input does
      not depend on the sensor's units, needs no running statistics (training and evaluation
      see the same transform) and keeps the ranking of the units (the winner is the largest).
    * ``scale``: ``a / scale``.
    * ``none``: ``a``.
    """
    if mode == "zscore":
        centred = activations - activations.mean()
        std = float(np.sqrt(np.mean(centred * centred)))
        out = centred / std if std > 1e-12 else centred
    elif mode == "scale":
        out = activations / scale
    else:
        out = activations
    return np.asarray(out, dtype=np.float32)


def _mlp(n_in: int, hidden: tuple[int, ...], n_out: int, activation: str) -> nn.Sequential:
    layers: list[nn.Module] = []
    width = n_in
    for size in hidden:
        layers.append(nn.Linear(width, size))
        layers.append(nn.ReLU() if activation == "relu" else nn.Tanh())
        width = size
    layers.append(nn.Linear(width, n_out))
    return nn.Sequential(*layers)


class QNetLearner(Learner):
    """SMDP DQN over the activation vector (``State.features``, length ``n_features``)."""

    #: the core passes the activation vector in ``State.features``
    needs_features = True

    def __init__(self, n_features: int, n_actions: int, config: QNetConfig, *, seed: int = 0):
        if n_features < 1 or n_actions < 1:
            raise SoptaError(
                f"qnet needs at least one feature and one action, got {n_features} and {n_actions}"
            )
        self.config = config
        self.n_features = int(n_features)
        self.n_actions = int(n_actions)
        self.gamma = float(config.gamma)
        self.device = _device(config.device)
        if config.num_threads is not None:
            torch.set_num_threads(config.num_threads)
        # seeded initialisation without touching torch's global generator
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(np.random.SeedSequence([seed, _SEED_TAG]).generate_state(1)[0]))
            online = _mlp(self.n_features, config.hidden_sizes, self.n_actions, config.activation)
        self.online = online.to(self.device)
        self.target = copy.deepcopy(self.online).requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=config.lr)
        self._rng = np.random.default_rng([int(seed), _SEED_TAG])

        capacity = config.buffer_size
        self._buffer: dict[str, np.ndarray] = {
            "x": np.zeros((capacity, self.n_features), dtype=np.float32),
            "action": np.zeros(capacity, dtype=np.int64),
            "reward": np.zeros(capacity, dtype=np.float32),
            "discount": np.zeros(capacity, dtype=np.float32),
            "x_next": np.zeros((capacity, self.n_features), dtype=np.float32),
            "mask": np.zeros(capacity, dtype=np.float32),
        }
        self._size = 0
        self._position = 0

        self.decisions = 0
        self.gradient_steps = 0
        self.episodes = 0
        self.last_loss = float("nan")
        self.epsilon = config.epsilon
        self._x: np.ndarray | None = None
        self._action = -1

    # -- helpers ---------------------------------------------------------------------------
    def _input(self, state: State) -> np.ndarray:
        features = state.features
        if features.shape != (self.n_features,):
            raise SoptaError(
                f"qnet: State.features has shape {features.shape}, expected ({self.n_features},) "
                "(the feature learner's activation vector)"
            )
        if not np.all(np.isfinite(features)):
            raise SoptaError("qnet: State.features holds non-finite values")
        return normalize_features(features, self.config.normalization, self.config.feature_scale)

    def _values(self, x: np.ndarray) -> torch.Tensor:
        with torch.no_grad():
            return self.online(torch.from_numpy(x).to(self.device).unsqueeze(0))[0]

    def _offered(self, state: State) -> np.ndarray | None:
        """The options ``state`` offers (None: all of them)."""
        if state.available is None:
            return None
        mask = np.asarray(state.available, dtype=bool)
        if mask.shape != (self.n_actions,) or not mask.any():
            raise SoptaError(
                f"qnet: State.available must be a boolean mask of {self.n_actions} options with "
                f"at least one True, got {state.available!r}"
            )
        return mask

    def _best(self, x: np.ndarray, offered: np.ndarray | None) -> int:
        # torch.argmax returns the first maximal index: ties go to the lowest option
        values = self._values(x)
        if offered is not None:
            values = values.masked_fill(torch.from_numpy(~offered).to(values.device), -torch.inf)
        return int(torch.argmax(values).item())

    def _choose(self, x: np.ndarray, offered: np.ndarray | None) -> int:
        """Epsilon-greedy among the offered options. (The bootstrap target of a stored
        transition maximises over every option: the replay buffer keeps no masks.)"""
        if self._rng.random() < self.epsilon:
            if offered is None:
                return int(self._rng.integers(self.n_actions))
            candidates = np.flatnonzero(offered)
            return int(candidates[self._rng.integers(len(candidates))])
        return self._best(x, offered)

    def _discount(self, duration: int) -> float:
        if duration < 1:
            raise SoptaError(f"qnet: an option must last at least one step, got {duration}")
        return self.gamma**duration

    def _store(self, reward: float, duration: int, x_next: np.ndarray, mask: float) -> None:
        if self._x is None:
            raise SoptaError("qnet: step() or end_episode() before begin_episode()")
        i = self._position
        buffer = self._buffer
        buffer["x"][i] = self._x
        buffer["action"][i] = self._action
        buffer["reward"][i] = reward * self.config.reward_scale
        buffer["discount"][i] = self._discount(duration)
        buffer["x_next"][i] = x_next
        buffer["mask"][i] = mask
        self._position = (i + 1) % self.config.buffer_size
        self._size = min(self._size + 1, self.config.buffer_size)
        self.decisions += 1
        config = self.config
        if self._size >= config.learning_starts and self.decisions % config.train_every == 0:
            for _ in range(config.gradient_steps):
                self._train_step()

    def _train_step(self) -> None:
        config = self.config
        batch = min(config.batch_size, self._size)
        index = self._rng.integers(self._size, size=batch)
        device = self.device

        def tensor(key: str) -> torch.Tensor:
            return torch.from_numpy(self._buffer[key][index]).to(device)

        x, action, reward = tensor("x"), tensor("action"), tensor("reward")
        discount, x_next, mask = tensor("discount"), tensor("x_next"), tensor("mask")
        with torch.no_grad():
            next_target = self.target(x_next)
            if config.double_q:
                best = self.online(x_next).argmax(dim=1, keepdim=True)
                bootstrap = next_target.gather(1, best).squeeze(1)
            else:
                bootstrap = next_target.max(dim=1).values
            y = reward + mask * discount * bootstrap
        q = self.online(x).gather(1, action.unsqueeze(1)).squeeze(1)
        loss = (
            functional.smooth_l1_loss(q, y) if config.loss == "huber" else functional.mse_loss(q, y)
        )
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if config.max_grad_norm is not None:
            nn.utils.clip_grad_norm_(self.online.parameters(), config.max_grad_norm)
        self.optimizer.step()
        self.gradient_steps += 1
        self.last_loss = float(loss.item())
        if config.target_update == "polyak":
            with torch.no_grad():
                for target, source in zip(
                    self.target.parameters(), self.online.parameters(), strict=True
                ):
                    target.mul_(1.0 - config.tau).add_(source, alpha=config.tau)
        elif self.gradient_steps % config.target_period == 0:
            self.target.load_state_dict(self.online.state_dict())

    def _apply_schedule(self) -> None:
        config = self.config
        self.epsilon = max(config.epsilon_min, config.epsilon * config.epsilon_decay**self.episodes)

    # -- the Learner interface -------------------------------------------------------------
    def begin_episode(self, state: State) -> int:
        self._apply_schedule()
        x = self._input(state)
        self._x, self._action = x, self._choose(x, self._offered(state))
        return self._action

    def step(self, reward: float, duration: int, state: State) -> int:
        x_next = self._input(state)
        self._store(float(reward), duration, x_next, 1.0)
        self._x, self._action = x_next, self._choose(x_next, self._offered(state))
        return self._action

    def end_episode(self, reward: float, duration: int, state: State, *, terminated: bool) -> None:
        x_next = self._input(state)
        bootstrap = not terminated and self.config.bootstrap_on_truncation
        self._store(float(reward), duration, x_next, 1.0 if bootstrap else 0.0)
        self._x, self._action = None, -1
        self.episodes += 1
        self._apply_schedule()

    def greedy(self, state: State) -> int:
        """The offered option of highest value (the lowest index on ties)."""
        return self._best(self._input(state), self._offered(state))

    def q_values(self, state: State) -> FloatArray:
        """The online network's value of every option in ``state``."""
        return self._values(self._input(state)).cpu().numpy().astype(np.float64)

    # -- persistence -----------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Networks, Adam moments, replay buffer, generator and counters (exact round trip),
        as a sopta state file (``.npz`` of plain arrays: nothing is pickled)."""
        arrays: dict[str, np.ndarray] = {}
        for prefix, network in (("online", self.online), ("target", self.target)):
            for name, value in network.state_dict().items():
                arrays[f"{prefix}.{name}"] = value.detach().cpu().numpy()
        for index, param in enumerate(self.online.parameters()):
            moments = self.optimizer.state.get(param)
            if moments:
                arrays[f"adam.{index}.step"] = np.asarray(float(moments["step"]))
                arrays[f"adam.{index}.exp_avg"] = moments["exp_avg"].detach().cpu().numpy()
                arrays[f"adam.{index}.exp_avg_sq"] = moments["exp_avg_sq"].detach().cpu().numpy()
        for key in _BUFFER_KEYS:
            arrays[f"buffer.{key}"] = self._buffer[key][: self._size]
        in_episode = self._x is not None
        arrays["x"] = self._x if self._x is not None else np.zeros(self.n_features, np.float32)
        save_state(
            path,
            kind="learner",
            name="qnet",
            arrays=arrays,
            meta={
                "config": self.config.model_dump(mode="json"),
                "n_features": self.n_features,
                "n_actions": self.n_actions,
                "buffer_size": self._size,
                "buffer_position": self._position,
                "decisions": self.decisions,
                "gradient_steps": self.gradient_steps,
                "episodes": self.episodes,
                "in_episode": in_episode,
                "action": self._action,
                "rng_state": self._rng.bit_generator.state,
            },
        )

    def load(self, path: str | Path) -> None:
        """Restore what :meth:`save` wrote. The network shapes (n_features, n_actions,
        hidden_sizes) must match; the hyper-parameters stay this learner's own."""
        # the sizes come from this learner's config, never from the file: two networks and
        # Adam's two moments, a full replay buffer, at most 8 bytes per number
        n_params = sum(p.numel() for p in self.online.parameters())
        per_transition = 2 * self.n_features + 4
        expected = 8 * (4 * n_params + self.config.buffer_size * per_transition + self.n_features)
        arrays, meta = load_state(path, kind="learner", name="qnet", max_bytes=expected + 65536)
        size = state_int(meta, "buffer_size", path)
        position = state_int(meta, "buffer_position", path)
        counters = (
            state_int(meta, "decisions", path),
            state_int(meta, "gradient_steps", path),
            state_int(meta, "episodes", path),
        )
        action = state_int(meta, "action", path, minimum=None)
        in_episode = meta.get("in_episode")
        if not isinstance(in_episode, bool):
            raise SoptaError(f"{path}: field 'in_episode' must be true or false")
        rng = np.random.default_rng()
        try:
            rng.bit_generator.state = meta["rng_state"]
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise SoptaError(
                f"{path}: field 'rng_state' is not a generator state ({exc})"
            ) from None
        capacity = self.config.buffer_size
        if not (0 <= size <= capacity and 0 <= position < capacity and min(counters) >= 0):
            raise SoptaError(
                f"{path}: replay buffer of {size} transitions (position {position}) does not fit "
                f"a buffer of {capacity}, or negative counters"
            )
        if in_episode and not 0 <= action < self.n_actions:
            raise SoptaError(f"{path}: saved action {action} outside 0..{self.n_actions - 1}")

        states = {}
        for prefix, network in (("online", self.online), ("target", self.target)):
            state = {}
            for name, value in network.state_dict().items():
                state[name] = _tensor(arrays, f"{prefix}.{name}", tuple(value.shape), path)
            states[prefix] = state
        optimizer_state: dict[int, dict[str, torch.Tensor]] = {}
        for index, param in enumerate(self.online.parameters()):
            keys = [f"adam.{index}.{part}" for part in ("step", "exp_avg", "exp_avg_sq")]
            present = [key in arrays for key in keys]
            if any(present) and not all(present):
                raise SoptaError(f"{path}: incomplete Adam state for parameter {index}")
            if all(present):
                optimizer_state[index] = {
                    "step": _tensor(arrays, keys[0], (), path),
                    "exp_avg": _tensor(arrays, keys[1], tuple(param.shape), path),
                    "exp_avg_sq": _tensor(arrays, keys[2], tuple(param.shape), path),
                }
        buffer = {}
        for key, shape in (
            ("x", (size, self.n_features)),
            ("action", (size,)),
            ("reward", (size,)),
            ("discount", (size,)),
            ("x_next", (size, self.n_features)),
            ("mask", (size,)),
        ):
            buffer[key] = _array(arrays, f"buffer.{key}", shape, path)
        if size and not (buffer["action"].min() >= 0 and buffer["action"].max() < self.n_actions):
            raise SoptaError(f"{path}: replay buffer holds actions outside 0..{self.n_actions - 1}")
        x = _array(arrays, "x", (self.n_features,), path)

        self.online.load_state_dict(states["online"])
        self.target.load_state_dict(states["target"])
        groups = self.optimizer.state_dict()["param_groups"]
        self.optimizer.load_state_dict({"state": optimizer_state, "param_groups": groups})
        for key in _BUFFER_KEYS:
            self._buffer[key][:size] = buffer[key]
        self._size, self._position = size, position
        self.decisions, self.gradient_steps, self.episodes = counters
        self._rng = rng
        self._x = x.astype(np.float32) if in_episode else None
        self._action = action if in_episode else -1
        self._apply_schedule()


def _device(name: str) -> torch.device:
    try:
        device = torch.device(name)
    except (RuntimeError, TypeError) as exc:
        raise SoptaError(f"qnet: invalid torch device {name!r} ({exc})") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise SoptaError(f"qnet: device {name!r} requested but CUDA is not available")
    return device


def _array(
    arrays: dict[str, np.ndarray], key: str, shape: tuple[int, ...], path: str | Path
) -> np.ndarray:
    if key not in arrays:
        raise SoptaError(f"{path}: qnet state has no {key!r} array")
    array = arrays[key]
    if array.shape != shape or array.dtype.kind not in "fi":
        raise SoptaError(
            f"{path}: {key!r} has shape {array.shape} ({array.dtype}), expected {shape} "
            "(was it saved with other n_features, n_actions or hidden_sizes?)"
        )
    if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
        raise SoptaError(f"{path}: {key!r} holds non-finite values")
    return array


def _tensor(
    arrays: dict[str, np.ndarray], key: str, shape: tuple[int, ...], path: str | Path
) -> torch.Tensor:
    return torch.from_numpy(np.array(_array(arrays, key, shape, path), dtype=np.float32))
