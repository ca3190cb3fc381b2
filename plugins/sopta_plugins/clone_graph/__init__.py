"""Built-in sopta plugin ``clone_graph``: the clone-structured cognitive graph of George et al.
(2021) as the Spatial Semantic Hierarchy's topological level (a ``sopta.PlaceModel``). See
docs/places_clone_graph.md.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

import sopta
from sopta import BenchmarkSpec, BuildContext, ComponentConfig, ComponentSpec, ConfigError

from ._model import CloneGraph

__all__ = ["CloneGraph", "CloneGraphConfig"]


class CloneGraphConfig(ComponentConfig):
    """Config of ``clone_graph``: an action-conditioned HMM with clones of every view."""

    type: Literal["clone_graph"] = Field("clone_graph", description="component type")
    n_clones: int = Field(
        10, ge=1, le=1000, description="hidden clones (candidate places) per view"
    )
    pseudocount: float = Field(
        1e-3, ge=0, le=1000, description="added to every transition count (a Dirichlet prior)"
    )
    em_iterations: int = Field(100, ge=0, le=100_000, description="most Baum-Welch iterations")
    viterbi_iterations: int = Field(
        20, ge=0, le=100_000, description="most hard-EM (Viterbi) iterations after EM"
    )
    tolerance: float = Field(
        1e-4,
        ge=0,
        le=1,
        description="a phase stops when an iteration gains less than this per execution (nats)",
    )
    accelerate: bool = Field(
        True, description="numba kernels (else the numpy references; same results to rounding)"
    )


def build_clone_graph(config: CloneGraphConfig, ctx: BuildContext) -> CloneGraph:
    if ctx.n_states is None or ctx.n_actions is None:
        raise ConfigError(
            "clone_graph needs the number of views and options (BuildContext.n_states and "
            f".n_actions), got {ctx.n_states} and {ctx.n_actions}"
        )
    return CloneGraph(
        ctx.n_states,
        ctx.n_actions,
        n_clones=config.n_clones,
        pseudocount=config.pseudocount,
        em_iterations=config.em_iterations,
        viterbi_iterations=config.viterbi_iterations,
        tolerance=config.tolerance,
        accelerate=config.accelerate,
    )


@sopta.hookimpl
def sopta_place_models() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="clone_graph",
            factory=build_clone_graph,
            config_model=CloneGraphConfig,
            description="clone-structured cognitive graph: EM/Viterbi-trained clones of every "
            "view, forward filtering (George et al. 2021)",
            load=CloneGraph.load,
        )
    ]


@sopta.hookimpl
def sopta_benchmarks() -> list[BenchmarkSpec]:
    from ._bench import run_clone_graph_benchmark

    return [
        BenchmarkSpec(
            name="clone_graph",
            run=run_clone_graph_benchmark,
            description="clone_graph Baum-Welch E-step executions/s, numba kernel vs numpy "
            "reference",
        )
    ]
