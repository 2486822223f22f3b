"""Plan metrics and the lower bounds plans are reported against (contract, "Metrics").

- tool path: home (if any) -> pick 1 -> place 1 -> pick 2 -> ... -> last place -> home (if any);
- ``direct_path``: the sum of start-goal distances of misplaced objects;
- the dependency graph (edge ``j -> i`` when ``i``'s goal footprint collides with ``j``'s start
  footprint) and its minimum feedback vertex set, exact by integer programming with lazily added
  cycle constraints, with a time limit and a greedy fallback that says it is not proven;
- ``action_bound = n_misplaced + |MFVS|``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from rearrange.placement import conflict_pairs

if TYPE_CHECKING:
    from rearrange.scene import Scene


class PlanLike(Protocol):
    """What :func:`plan_metrics` reads of a plan (a :class:`~rearrange.plans.Plan`); a protocol,
    so that this module does not import the plan module, which imports it."""

    @property
    def scene(self) -> Scene: ...

    @property
    def actions(self) -> Sequence[Any]: ...


@dataclass(frozen=True)
class PlanMetrics:
    """Path lengths and counts of one plan."""

    path_length: float
    loaded_path: float
    empty_path: float
    actions: int
    buffer_moves: int

    def as_dict(self) -> dict[str, float | int]:
        """The contract's ``metrics`` keys (lengths rounded to 1e-6)."""
        return {
            "path_length": round(self.path_length, 6),
            "loaded_path": round(self.loaded_path, 6),
            "empty_path": round(self.empty_path, 6),
            "actions": self.actions,
            "buffer_moves": self.buffer_moves,
        }


def tool_path(
    picks: NDArray[np.float64], places: NDArray[np.float64], home: Sequence[float] | None = None
) -> tuple[float, float]:
    """``(loaded, empty)`` path of a tool visiting ``picks[k] -> places[k]`` in order.

    ``picks`` and ``places`` are ``(m, 2+)`` arrays (only x, y are used).
    """
    if len(picks) == 0:
        return 0.0, 0.0
    a = np.asarray(picks, dtype=float)[:, :2]
    b = np.asarray(places, dtype=float)[:, :2]
    loaded = float(np.hypot(*(b - a).T).sum())
    empty = float(np.hypot(*(a[1:] - b[:-1]).T).sum()) if len(a) > 1 else 0.0
    if home is not None:
        h = np.asarray(home, dtype=float)[:2]
        empty += float(np.hypot(*(a[0] - h)) + np.hypot(*(b[-1] - h)))
    return loaded, empty


def plan_metrics(plan: PlanLike, scene: Scene | None = None) -> PlanMetrics:
    """Metrics of ``plan`` (against ``scene``, default the plan's own)."""
    sc = plan.scene if scene is None else scene
    picks = np.array([[a.pick.x, a.pick.y] for a in plan.actions]).reshape(-1, 2)
    places = np.array([[a.place.x, a.place.y] for a in plan.actions]).reshape(-1, 2)
    home = (sc.home.x, sc.home.y) if sc.home is not None else None
    loaded, empty = tool_path(picks, places, home)
    goal = 0
    for a in plan.actions:
        k = sc.index.get(a.object)
        if k is not None and a.place.same(sc.objects[k].goal):
            goal += 1
    n = len(plan.actions)
    return PlanMetrics(loaded + empty, loaded, empty, n, n - goal)


def direct_path(scene: Scene) -> float:
    """Sum of start-goal distances of misplaced objects: a lower bound on any loaded path."""
    d = scene.goals[:, :2] - scene.starts[:, :2]
    return float(np.hypot(d[:, 0], d[:, 1])[scene.misplaced].sum())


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


@dataclass(frozen=True)
class FVS:
    """A feedback vertex set: ``nodes``, a proven ``lower_bound`` and whether it is optimal."""

    nodes: frozenset[int]
    lower_bound: int
    optimal: bool

    @property
    def size(self) -> int:
        """Number of nodes in the set."""
        return len(self.nodes)


def is_acyclic_without(graph: nx.DiGraph, removed: set[int] | frozenset[int]) -> bool:
    """Is ``graph`` minus ``removed`` a DAG?"""
    return nx.is_directed_acyclic_graph(graph.subgraph(set(graph) - set(removed)))


def greedy_fvs(graph: nx.DiGraph) -> frozenset[int]:
    """A (not necessarily minimum) feedback vertex set by reductions and a degree heuristic.

    Repeatedly drops nodes that cannot be on a cycle, takes a self-loop or else the node with the
    largest ``in * out`` degree; then removes redundant choices.
    """
    g = nx.DiGraph(graph)
    chosen: list[int] = []
    while True:
        changed = True
        while changed:
            changed = False
            for v in list(g):
                if g.in_degree(v) == 0 or g.out_degree(v) == 0:
                    g.remove_node(v)
                    changed = True
        if g.number_of_nodes() == 0:
            break
        loops = [v for v in g if g.has_edge(v, v)]
        v = loops[0] if loops else max(g, key=lambda u: (g.in_degree(u) * g.out_degree(u), -u))
        chosen.append(v)
        g.remove_node(v)
    result = set(chosen)
    for v in sorted(chosen, key=lambda u: graph.in_degree(u) * graph.out_degree(u)):
        if is_acyclic_without(graph, result - {v}):
            result.discard(v)
    return frozenset(result)


def _short_cycles(g: nx.DiGraph, limit: int) -> list[list[int]]:
    """For each node, a shortest cycle through it (BFS); at most ``limit`` distinct cycles."""
    found: dict[frozenset[int], list[int]] = {}
    for v in g:
        if g.has_edge(v, v):
            found.setdefault(frozenset([v]), [v])
            continue
        parent = {v: v}
        frontier = [v]
        hit = None
        while frontier and hit is None:
            nxt = []
            for u in frontier:
                for w in g.successors(u):
                    if w == v:
                        hit = u
                        break
                    if w not in parent:
                        parent[w] = u
                        nxt.append(w)
                if hit is not None:
                    break
            frontier = nxt
        if hit is not None:
            cyc = [hit]
            while cyc[-1] != v:
                cyc.append(parent[cyc[-1]])
            found.setdefault(frozenset(cyc), cyc)
        if len(found) >= limit:
            break
    return list(found.values())


def _exact_scc(g: nx.DiGraph, deadline: float) -> tuple[frozenset[int], int, bool]:
    """Minimum FVS of one strongly connected graph: (set, lower bound, optimal)."""
    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import lil_array

    nodes = sorted(g)
    pos = {v: i for i, v in enumerate(nodes)}
    cycles: dict[frozenset[int], None] = {}
    for c in nx.simple_cycles(g, length_bound=3):
        cycles[frozenset(c)] = None
        if len(cycles) > 20000:
            break
    for c in _short_cycles(g, 10 * len(nodes)):
        cycles[frozenset(c)] = None
    lower = 1
    best = greedy_fvs(g)
    while True:
        remaining = deadline - time.perf_counter()
        if remaining <= 0:
            break
        rows = list(cycles)
        a = lil_array((len(rows), len(nodes)))
        for r, cyc in enumerate(rows):
            for v in cyc:
                a[r, pos[v]] = 1
        res = milp(
            c=np.ones(len(nodes)),
            constraints=[LinearConstraint(a.tocsr(), lb=np.ones(len(rows)), ub=np.inf)],
            integrality=np.ones(len(nodes)),
            bounds=Bounds(0, 1),
            options={"time_limit": max(0.01, remaining)},
        )
        if res.x is None:
            break
        chosen = frozenset(nodes[i] for i in np.flatnonzero(res.x > 0.5))
        if res.status == 0:
            # Optimal for the cycles known so far: a valid lower bound for the whole graph.
            lower = max(lower, len(chosen))
        rest = g.subgraph(set(nodes) - chosen)
        if nx.is_directed_acyclic_graph(rest):
            if res.status == 0:
                return chosen, len(chosen), True
            if len(chosen) < len(best):
                best = chosen
            break
        new = 0
        for comp in nx.strongly_connected_components(rest):
            if len(comp) > 1 or any(rest.has_edge(v, v) for v in comp):
                for c in _short_cycles(rest.subgraph(comp), 4 * len(comp)):
                    key = frozenset(c)
                    if key not in cycles:
                        cycles[key] = None
                        new += 1
        if new == 0:
            break
    return best, min(lower, len(best)), len(best) == lower


def minimum_fvs(graph: nx.DiGraph, time_limit: float = 5.0) -> FVS:
    """Minimum feedback vertex set, exact within ``time_limit`` seconds, else greedy (unproven).

    Each strongly connected component is solved on its own by ``scipy.optimize.milp`` over the
    cycles found so far (all cycles of length <= 3 and a shortest cycle through every node to
    begin with); cycles left in the remainder are added and the program solved again until none
    is left. An optimum over a subset of cycles is a lower bound, so ``lower_bound`` is always
    valid even when the time runs out.
    """
    deadline = time.perf_counter() + time_limit
    nodes: set[int] = set()
    lower = 0
    optimal = True
    for comp in nx.strongly_connected_components(graph):
        sub = graph.subgraph(comp)
        if len(comp) == 1:
            v = next(iter(comp))
            if sub.has_edge(v, v):
                nodes.add(v)
                lower += 1
            continue
        chosen, lb, opt = _exact_scc(nx.DiGraph(sub), deadline)
        nodes |= chosen
        lower += lb
        optimal &= opt
    return FVS(frozenset(nodes), lower, optimal)


@dataclass(frozen=True)
class Bounds:
    """Lower bounds of one scene: actions and loaded path."""

    n_misplaced: int
    fvs: FVS
    direct_path: float

    @property
    def action_bound(self) -> int:
        """``n_misplaced + |MFVS|`` (the proven lower bound of the FVS when not optimal)."""
        return self.n_misplaced + self.fvs.lower_bound


def lower_bounds(scene: Scene, time_limit: float = 5.0) -> Bounds:
    """The contract's lower bounds of ``scene``."""
    fvs = minimum_fvs(dependency_graph(scene), time_limit)
    return Bounds(int(scene.misplaced.sum()), fvs, direct_path(scene))


def action_bound(scene: Scene, time_limit: float = 5.0) -> int:
    """``n_misplaced + |minimum feedback vertex set|`` of the dependency graph."""
    return lower_bounds(scene, time_limit).action_bound
