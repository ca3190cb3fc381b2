"""Built-in sopta plugin ``clone_graph``: the clone-structured cognitive graph of George et al.
(2021) as the Spatial Semantic Hierarchy's topological level. See docs/places_clone_graph.md.
"""

from __future__ import annotations

from ._model import CloneGraph

__all__ = ["CloneGraph"]
