"""The action bound's two terms when a plan chooses the assignment (docs/variants.md).

With interchangeable objects (a class) and objects without a goal, *which* object ends on which
goal pose is the plan's choice. :func:`fewest_moved` is the fewest objects that must move over
every choice (an optimal assignment); :func:`sure_graph` keeps only the dependency edges that
hold under every choice, so its minimum feedback vertex set is a valid term for every plan.
Without these variants both are the contract's ``n_misplaced`` and dependency graph.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from rearrange.placement import conflict_pairs, same_pose

if TYPE_CHECKING:
    from rearrange.scene import Scene


def _start_goal_conflicts(scene: Scene) -> NDArray[np.bool_]:
    """``c[j, i]``: object ``j``'s start footprint conflicts with ``i``'s goal footprint
    (objects without a goal have none). Undecided ellipse pairs count as free (bounds)."""
    n = scene.n
    c = np.zeros((n, n), dtype=bool)
    has = np.array([o.goal is not None for o in scene.objects], dtype=bool)
    gi = np.flatnonzero(has)
    if len(gi):
        a, b = conflict_pairs(scene.goal_prints.take(gi), scene.start_prints, scene.clearance,
                              undecided=False)
        c[b, gi[a]] = True
    return c


def fewest_moved(scene: Scene) -> int:
    """The fewest objects any valid plan moves at least once.

    Per group (a class, or one object): every goal pose of the group ends filled by a member
    at that pose, so a member that fills a goal other than its start pose moved; a member that
    fills none moved when its start conflicts with any goal footprint (that goal's filler ends
    there). The minimum over assignments is a linear assignment problem with 0/1 costs.
    """
    from scipy.optimize import linear_sum_assignment

    blocks: NDArray[np.bool_] = np.asarray(_start_goal_conflicts(scene).any(axis=1))
    total = 0
    for members, owners in scene.groups:
        m, q = len(members), len(owners)
        cost = np.zeros((m, m))
        for r, i in enumerate(members):
            s = scene.starts[i]
            for col, j in enumerate(owners):
                cost[r, col] = 0.0 if same_pose(s, scene.goals[j]) else 1.0
            cost[r, q:] = 1.0 if blocks[i] else 0.0
        rows, cols = linear_sum_assignment(cost)
        total += round(cost[rows, cols].sum())
    return total


def sure_graph(scene: Scene) -> nx.DiGraph:
    """Dependency edges that hold under every assignment: ``j -> i`` when ``j``'s start
    conflicts with *every* goal pose ``i`` may fill. Nodes: the objects that end on a goal
    whatever the plan chooses (members of groups with as many goals as members; a lone object
    only when misplaced). Objects that may end anywhere have no in-edges, so they lie on no
    cycle and are left out."""
    c = _start_goal_conflicts(scene)
    nodes: list[tuple[int, NDArray[np.bool_]]] = []
    for members, owners in scene.groups:
        if len(owners) != len(members):
            continue
        sure: NDArray[np.bool_] = np.asarray(c[:, list(owners)].all(axis=1))
        nodes += [(i, sure) for i in members if len(members) > 1 or scene.misplaced[i]]
    g = nx.DiGraph()
    g.add_nodes_from(i for i, _ in nodes)
    for i, sure in nodes:
        g.add_edges_from((j, i) for j in g if j != i and sure[j])
    return g
