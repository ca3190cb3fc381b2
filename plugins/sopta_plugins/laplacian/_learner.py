"""The ``laplacian`` feature learner: a graph-drawing encoding of the scan, quantized."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

import sopta
from sopta import FloatArray, IntArray

from ._config import NAME, LaplacianConfig
from ._encoder import LaplacianEncoder, fit_laplacian_encoder

__all__ = ["LaplacianFeatures"]

#: version of the saved-state layout below (bump on incompatible changes)
STATE_VERSION = 1
#: recently encoded sensations kept: the agent asks for the winner and hill climbing for
#: activations of the same scan within one primitive step
_CODE_CACHE = 8
_QUANTIZER = "quantizer."


class LaplacianFeatures(sopta.FeatureLearner):
    """A GNG or SOM over the Laplacian encoding of the scan.

    The scan alone often says little about how far two poses are apart (a rotation of a few
    degrees moves every beam; two ends of a corridor look alike), so a unit of a map of raw
    scans collects views, and hill climbing on its activation ends wherever the view is best
    matched. Measuring distance in an encoding that follows the walk's temporal distance
    makes a unit's basin a set of poses a few steps from each other, so that its maximum is
    meant to be a place.

    Activation of unit i for scan x: ``-||f(x) - c_i||`` with ``f`` the encoding
    (:meth:`encode`) and ``c_i`` the unit's code (:attr:`unit_codes`). ``prototypes`` are the
    units' views: for each unit the kept scan of the walk whose code is nearest its own.
    """

    def __init__(self, config: LaplacianConfig, dim: int, seed: int) -> None:
        if dim < 1:
            raise sopta.SoptaError(f"{NAME}: the input dimension must be >= 1, got {dim}")
        self.config = config
        self.dim = int(dim)
        self.seed = int(seed)
        rng = np.random.default_rng([self.seed, 0x1A9])
        # the random basis is drawn at construction, so it depends on the seed alone
        self._omega = rng.normal(size=(self.dim, config.basis))
        self._phase = rng.uniform(0.0, 2.0 * np.pi, size=config.basis)
        self._quantizer = _build_quantizer(config, self.seed)
        self._buffer = np.empty((0, self.dim))
        self._buffered = 0
        self._segment_starts: list[int] = []
        self._samples_seen = 0
        self._encoder: LaplacianEncoder | None = None
        self._views = np.zeros((0, self.dim))
        self._view_codes = np.zeros((0, config.dims))
        self._prototypes_cache: FloatArray | None = None
        self._codes: dict[bytes, FloatArray] = {}

    # -- sizes and state -------------------------------------------------------------------
    @property
    def n_units(self) -> int:
        return self._quantizer.n_units if self._encoder is not None else 0

    @property
    def max_units(self) -> int:
        return self._quantizer.max_units

    @property
    def samples_seen(self) -> int:
        return self._samples_seen

    @property
    def encoder(self) -> LaplacianEncoder | None:
        """The solved encoding, or None while the walk's first samples are still coming."""
        return self._encoder

    @property
    def quantizer(self) -> sopta.FeatureLearner:
        """The GNG or SOM on the encoding."""
        return self._quantizer

    @property
    def unit_codes(self) -> FloatArray:
        self._ready()
        return self._quantizer.prototypes

    @property
    def prototypes(self) -> FloatArray:
        """Each unit's view (n_units, dim): the kept scan whose code is nearest the unit's."""
        if self._prototypes_cache is None:
            if self.n_units == 0:
                cache = np.zeros((0, self.dim))
            else:
                nearest = _nearest(self._view_codes, self._quantizer.prototypes)
                cache = np.ascontiguousarray(self._views[nearest])
            cache.flags.writeable = False
            self._prototypes_cache = cache
        return self._prototypes_cache

    # -- training --------------------------------------------------------------------------
    def new_segment(self) -> None:
        """The robot was moved: the next sample is not a step away from the last one."""
        if self._encoder is None and self._buffered > 0:
            if not self._segment_starts or self._segment_starts[-1] != self._buffered:
                self._segment_starts.append(self._buffered)

    def partial_fit(self, samples: FloatArray) -> None:
        """Keep the walk's first ``encoder_samples`` samples; at the last of them solve the
        encoding and train the quantizer on their codes, in order; later samples are encoded
        and go to the quantizer as they come."""
        data = sopta.checked_samples(samples, self.dim, NAME)
        if len(data) == 0:
            return
        rest = data
        if self._encoder is None:
            needed = self.config.encoder_samples - self._buffered
            taken, rest = data[:needed], data[needed:]
            self._keep(taken)
            if self._buffered == self.config.encoder_samples:
                self._solve()
        if len(rest):
            self._quantizer.partial_fit(self._encode_rows(rest))
        self._samples_seen += len(data)
        self._prototypes_cache = None

    def _keep(self, rows: FloatArray) -> None:
        if self._buffer.shape[0] < self._buffered + len(rows):
            grown = max(
                self._buffered + len(rows),
                min(2 * len(self._buffer) + 1024, self.config.encoder_samples),
            )
            buffer = np.empty((grown, self.dim))
            buffer[: self._buffered] = self._buffer[: self._buffered]
            self._buffer = buffer
        self._buffer[self._buffered : self._buffered + len(rows)] = rows
        self._buffered += len(rows)

    def _solve(self) -> None:
        c = self.config
        walk = self._buffer[: self._buffered]
        # a stream of its own for the pairs that set the kernel's scale
        rng = np.random.default_rng([self.seed, 0x5CA1E])
        self._encoder = fit_laplacian_encoder(
            walk,
            np.asarray(self._segment_starts, dtype=np.int64),
            omega=self._omega,
            phase=self._phase,
            dims=c.dims,
            bandwidth=c.bandwidth,
            window=c.window,
            ridge=c.ridge,
            rng=rng,
        )
        codes = self._encoder.encode(walk)
        kept = np.unique(np.linspace(0, len(walk) - 1, min(c.views_kept, len(walk))).astype(int))
        self._views = walk[kept].copy()
        self._view_codes = codes[kept].copy()
        self._quantizer.partial_fit(codes)
        self._buffer = np.empty((0, self.dim))

    # -- queries ---------------------------------------------------------------------------
    def encode(self, samples: FloatArray) -> FloatArray:
        """The codes ``f(x)`` of ``samples`` (n, dim), shape (n, dims)."""
        data = sopta.checked_samples(samples, self.dim, NAME)
        self._ready()
        return self._encode_rows(data)

    def _encode_rows(self, rows: FloatArray) -> FloatArray:
        assert self._encoder is not None
        return self._encoder.encode(rows)

    def _code(self, x: FloatArray) -> FloatArray:
        x = sopta.checked_input(x, self.dim, NAME)
        self._ready()
        key = x.tobytes()
        code = self._codes.get(key)
        if code is None:
            code = self._encode_rows(x[None, :])[0]
            if len(self._codes) >= _CODE_CACHE:
                del self._codes[next(iter(self._codes))]
            self._codes[key] = code
        return code

    def winner(self, x: FloatArray) -> int:
        return self._quantizer.winner(self._code(x))

    def winners(self, samples: FloatArray) -> IntArray:
        return self._quantizer.winners(self.encode(samples))

    def activations(self, x: FloatArray) -> FloatArray:
        """``-||f(x) - c_i||`` for every unit i."""
        return self._quantizer.activations(self._code(x))

    def activation(self, x: FloatArray, unit: int) -> float:
        return self._quantizer.activation(self._code(x), unit)

    def quantization_error(self, samples: FloatArray) -> float:
        """Mean distance, in the encoding, from each sample's code to its winner's."""
        return self._quantizer.quantization_error(self.encode(samples))

    def _ready(self) -> None:
        if self._encoder is None:
            raise sopta.SoptaError(
                f"{NAME}: no encoding yet: it is learned from the walk's first "
                f"{self.config.encoder_samples} samples and {self._buffered} have come "
                "(explore longer or lower encoder_samples)"
            )
        if self._quantizer.n_units == 0:
            raise sopta.SoptaError(f"{NAME}: the quantizer has no units yet")

    # -- persistence -----------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write the encoder, the quantizer (its own state, nested), the kept views and, while
        the encoding is not solved yet, the walk so far (safe npz, no pickle)."""
        arrays: dict[str, np.ndarray] = {
            "omega": self._omega,
            "phase": self._phase,
            "buffer": self._buffer[: self._buffered].copy(),
            "segment_starts": np.asarray(self._segment_starts, dtype=np.int64),
            "views": self._views,
            "view_codes": self._view_codes,
        }
        encoder = self._encoder
        if encoder is not None:
            arrays.update(mean=encoder.mean, projection=encoder.projection)
            arrays.update(slowness=encoder.slowness)
        quantizer_arrays, quantizer_meta = _nested_state(self._quantizer, self.config)
        arrays.update({_QUANTIZER + k: v for k, v in quantizer_arrays.items()})
        sopta.save_state(
            path,
            kind="feature_learner",
            name=NAME,
            arrays=arrays,
            meta={
                "state_version": STATE_VERSION,
                "config": self.config.model_dump(mode="json"),
                "dim": self.dim,
                "seed": self.seed,
                "samples_seen": self._samples_seen,
                "length_scale": None if encoder is None else encoder.length_scale,
                "quantizer_meta": quantizer_meta,
            },
        )

    @classmethod
    def load(cls, path: str | Path) -> LaplacianFeatures:
        """Read features written by :meth:`save`; anything inconsistent raises SoptaError."""
        arrays, meta = sopta.load_state(path, kind="feature_learner", name=NAME)
        where = f"{path}: {NAME} state"
        if meta.get("state_version") != STATE_VERSION:
            raise sopta.SoptaError(
                f"{where} has layout version {meta.get('state_version')!r}, "
                f"this sopta reads version {STATE_VERSION}"
            )
        if not isinstance(meta.get("config"), dict):
            raise sopta.SoptaError(f"{where}: field 'config' must be an object")
        try:
            config = LaplacianConfig.model_validate(meta["config"])
        except ValidationError as exc:
            raise sopta.SoptaError(f"{where} has an invalid config: {exc}") from None
        dim = sopta.state_int(meta, "dim", where)
        seed = sopta.state_int(meta, "seed", where)
        seen = sopta.state_int(meta, "samples_seen", where)
        if not 1 <= dim <= 100_000:
            raise sopta.SoptaError(f"{where}: field 'dim' = {dim} is not a usable dimension")
        learner = cls(config, dim, seed)
        d, basis = config.dims, config.basis
        omega = _array(arrays, "omega", (dim, basis), where)
        phase = _array(arrays, "phase", (basis,), where)
        if not (np.array_equal(omega, learner._omega) and np.array_equal(phase, learner._phase)):
            raise sopta.SoptaError(f"{where}: the random basis is not the one of its seed")
        buffer = _array(arrays, "buffer", (None, dim), where)
        starts = arrays.get("segment_starts")
        if starts is None or starts.dtype != np.int64 or starts.ndim != 1:
            raise sopta.SoptaError(f"{where}: array 'segment_starts' is missing or not int64")
        views = _array(arrays, "views", (None, dim), where)
        view_codes = _array(arrays, "view_codes", (len(views), d), where)
        solved = "projection" in arrays
        if len(buffer) > config.encoder_samples or (solved and len(buffer)):
            raise sopta.SoptaError(f"{where} is inconsistent: {len(buffer)} buffered samples")
        if not solved and (len(buffer) != seen or len(views)):
            raise sopta.SoptaError(f"{where} is inconsistent: {seen} samples seen, unsolved")
        if solved and seen < config.encoder_samples:
            raise sopta.SoptaError(f"{where} is inconsistent: solved after {seen} samples")
        if np.any(np.diff(starts) <= 0) or (len(starts) and (starts[0] < 1)):
            raise sopta.SoptaError(f"{where}: segment starts must increase from 1")
        learner._buffer = buffer.copy()
        learner._buffered = len(buffer)
        learner._segment_starts = [int(s) for s in starts]
        learner._samples_seen = seen
        learner._views = views.copy()
        learner._view_codes = view_codes.copy()
        if solved:
            scale = meta.get("length_scale")
            if not isinstance(scale, float) or not np.isfinite(scale) or scale <= 0.0:
                raise sopta.SoptaError(f"{where}: field 'length_scale' must be a float > 0")
            learner._encoder = LaplacianEncoder(
                omega=learner._omega,
                phase=learner._phase,
                length_scale=scale,
                mean=_array(arrays, "mean", (basis,), where).copy(),
                projection=_array(arrays, "projection", (basis, d), where).copy(),
                slowness=_array(arrays, "slowness", (d,), where).copy(),
            )
        quantizer_arrays = {
            k[len(_QUANTIZER) :]: v for k, v in arrays.items() if k.startswith(_QUANTIZER)
        }
        learner._quantizer = _load_nested(config, quantizer_arrays, meta.get("quantizer_meta"))
        if learner._quantizer.dim != d:
            raise sopta.SoptaError(f"{where}: the quantizer takes {learner._quantizer.dim}-d codes")
        return learner


def _build_quantizer(config: LaplacianConfig, seed: int) -> sopta.FeatureLearner:
    model = config.quantizer_model()
    built = sopta.get_registry().build(
        "feature_learner", model, sopta.BuildContext(seed=seed, observation_size=config.dims)
    )
    if not isinstance(built, sopta.FeatureLearner):
        raise sopta.SoptaError(f"{NAME}: quantizer {model.type!r} is not a FeatureLearner")  # type: ignore[attr-defined]
    return built


def _nested_state(
    quantizer: sopta.FeatureLearner, config: LaplacianConfig
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The quantizer's own state file, as arrays and meta to embed in ours."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "quantizer.npz"
        quantizer.save(path)
        return sopta.load_state(path, kind="feature_learner", name=config.quantizer["type"])


def _load_nested(
    config: LaplacianConfig, arrays: dict[str, np.ndarray], meta: Any
) -> sopta.FeatureLearner:
    """The quantizer back from its embedded state, through its own loader."""
    name = config.quantizer["type"]
    if not isinstance(meta, dict):
        raise sopta.SoptaError(f"{NAME} state: field 'quantizer_meta' must be an object")
    spec = sopta.get_registry().get("feature_learner", name).spec
    if spec.load is None:
        raise sopta.SoptaError(f"{NAME}: quantizer {name!r} cannot load saved features")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "quantizer.npz"
        sopta.save_state(path, kind="feature_learner", name=name, arrays=arrays, meta=meta)
        loaded = spec.load(path)
    if not isinstance(loaded, sopta.FeatureLearner):
        raise sopta.SoptaError(f"{NAME}: loading the quantizer did not give a FeatureLearner")
    return loaded


def _nearest(points: FloatArray, centres: FloatArray) -> IntArray:
    """Index of the point nearest each centre."""
    d2 = (
        np.einsum("ij,ij->i", centres, centres)[:, None]
        - 2.0 * centres @ points.T
        + np.einsum("ij,ij->i", points, points)[None, :]
    )
    return np.asarray(d2.argmin(axis=1), dtype=np.int64)


def _array(
    arrays: dict[str, np.ndarray], key: str, shape: tuple[int | None, ...], where: str
) -> np.ndarray:
    if key not in arrays:
        raise sopta.SoptaError(f"{where}: missing array {key!r}")
    value = arrays[key]
    if value.dtype != np.float64:
        raise sopta.SoptaError(f"{where}: array {key!r} has dtype {value.dtype}, expected float64")
    if value.ndim != len(shape) or any(
        s is not None and s != v for s, v in zip(shape, value.shape, strict=False)
    ):
        raise sopta.SoptaError(f"{where}: array {key!r} has shape {value.shape}, expected {shape}")
    if not np.all(np.isfinite(value)):
        raise sopta.SoptaError(f"{where}: array {key!r} has non-finite values")
    return value
