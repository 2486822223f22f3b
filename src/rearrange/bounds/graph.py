"""The dependency graph of a scene (contract, "Metrics").

Edge ``j -> i`` when ``i``'s goal footprint conflicts with ``j``'s start footprint, so ``j`` must
move before ``i`` reaches its goal.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import networkx as nx
import numpy as np

from rearrange.placement import conflict_pairs

if TYPE_CHECKING:
    from rearrange.scene import Scene


def dependency_graph(scene: Scene) -> nx.DiGraph:
    """Edge ``j -> i`` when ``i``'s goal footprint collides with ``j``'s start footprint.

    Nodes are object indices of the misplaced objects; ``j`` must leave its start before ``i``
    can reach its goal. The collision rule is the placement rule (clearance included).
    """
    g = nx.DiGraph()
    idx = np.flatnonzero(scene.misplaced)
    g.add_nodes_from(idx.tolist())
    if len(idx) < 2:
        return g
    # A pair undecided at the finest ellipse bracket adds no edge: the bounds stay valid.
    gi, sj = conflict_pairs(scene.goal_prints.take(idx), scene.start_prints.take(idx),
                            scene.clearance, undecided=False)
    keep = gi != sj
    gi, sj = gi[keep], sj[keep]
    g.add_edges_from((int(idx[j]), int(idx[i])) for i, j in zip(gi, sj, strict=True))
    return g
