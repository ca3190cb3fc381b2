"""The ``laplacian`` config section: the encoder's parameters and the GNG or SOM on top."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, ValidationError, field_validator

import sopta

__all__ = ["LaplacianConfig"]

NAME = "laplacian"


class LaplacianConfig(sopta.ComponentConfig):
    """Features whose maxima are places: an encoding of the scan learned from the exploration
    walk by the Laplacian's graph-drawing objective (distance in it follows how many steps
    apart two scans were seen), with a GNG or SOM (``quantizer``) learned on the encoding.

    The first ``encoder_samples`` samples of the walk are kept; when the last of them arrives
    the encoding is solved, the quantizer is trained on their codes in order, and every later
    sample goes to the quantizer as it comes."""

    type: Literal["laplacian"] = "laplacian"
    encoder_samples: int = Field(
        50_000,
        ge=20,
        le=1_000_000,
        description="samples of the walk the encoding is learned from (the walk's first ones)",
    )
    dims: int = Field(16, ge=1, le=512, description="size of the encoding (its coordinates)")
    basis: int = Field(
        256,
        ge=2,
        le=4096,
        description="random Fourier features of the scan the encoding is a linear map of",
    )
    bandwidth: float = Field(
        0.5,
        gt=0.0,
        le=100.0,
        description="the features' kernel width, as a multiple of the median distance between "
        "two of the walk's scans",
    )
    window: int = Field(
        1,
        ge=1,
        le=100,
        description="scans at most this many steps apart on the walk are joined (graph edges)",
    )
    ridge: float = Field(
        1e-3,
        ge=0.0,
        le=1.0,
        description="added to the features' covariance, relative to its mean variance",
    )
    views_kept: int = Field(
        1000,
        ge=1,
        le=100_000,
        description="scans of the walk kept to show each unit's view (its prototype scan)",
    )
    quantizer: dict[str, Any] = Field(
        default_factory=lambda: {"type": "gng"},
        description="the GNG or SOM learned on the encoding: a feature learner's config "
        "section (its type and settings)",
    )

    @field_validator("quantizer")
    @classmethod
    def _valid_quantizer(cls, value: dict[str, Any]) -> dict[str, Any]:
        kind = value.get("type")
        if not isinstance(kind, str):
            raise ValueError("needs a 'type' (a feature learner: gng, som, ...)")
        if kind == NAME:
            raise ValueError("cannot be laplacian itself")
        try:
            component = sopta.get_registry().get("feature_learner", kind)
        except sopta.SoptaError as exc:
            raise ValueError(str(exc)) from None
        try:
            model = component.spec.config_model.model_validate(value)
        except ValidationError as exc:
            raise ValueError(f"{kind}: {exc}") from None
        return dict(model.model_dump(mode="json"))

    def quantizer_model(self) -> sopta.ComponentConfig:
        """The quantizer's validated config model."""
        spec = sopta.get_registry().get("feature_learner", self.quantizer["type"]).spec
        model: sopta.ComponentConfig = spec.config_model.model_validate(self.quantizer)
        return model
