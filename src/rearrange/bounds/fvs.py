"""Feedback vertex sets: the one home of every solver the package uses.

- :func:`minimum_fvs`: exact by integer programming per strongly connected component, with lazily
  added cycle constraints and a time limit; when cut short, a greedy set and a proven lower bound
  (the best of the integer programs' and a linear relaxation's). Large components are first
  shrunk by reductions that keep the minimum size (:func:`reduce_graph`).
- :func:`anneal_fvs`: a small set on large kernels by simulated annealing, no clock
  (:func:`reduced_greedy_fvs` keeps it when it beats the degree greedy).
- :func:`fvs_bits`: the same question on small graphs given as bit sets (successor masks), by
  enumeration of subsets in size order within a budget: the planners' inner loops ask it often.
"""

from __future__ import annotations

import bisect
import functools
import heapq
import itertools
import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import networkx as nx
import numpy as np

#: Strongly connected components above this size enumerate their short cycles with
#: :func:`_cycles_upto3` (deadline-aware) instead of networkx's ``simple_cycles``.
LARGE_SCC = 400
#: Cycle cores above this size take the bit-set greedy's choices from :func:`_degree_greedy`.
LARGE_CORE = 256
#: Acyclicity checks the bit-set search may spend before going greedy.
EXACT_FVS_CHECKS = 2000
#: Strongly connected components of at least this many nodes are reduced (:func:`reduce_graph`)
#: and their remainders also get the relaxation's bound; smaller ones are solved as they are
#: (their programs are fast, and the planners' plans rest on the sets they give).
REDUCE_FROM = LARGE_SCC
#: Rounds of cycle separation for the linear relaxation's lower bound (:func:`_lp_bound`).
LP_ROUNDS = 50
#: Dijkstra sources per block in :func:`_lp_bound`.
LP_SOURCES = 256
#: Share of the remaining time the relaxation's bound may take before the integer programs.
LP_SHARE = 0.25
#: Work :func:`swap_improve` may spend: cycle searches plus the nodes they visit.
SWAP_CHECKS = 2_000_000
#: :func:`anneal_fvs` (Galinier, Lemamou and Bouzidi 2013): starting temperature, cooling
#: factor per temperature, moves per temperature (times the nodes, at most ANNEAL_LEVEL_MOVES),
#: temperatures without a new best before a run stops (at most ANNEAL_LEVELS in all), moves of
#: all runs of one call together (the work bound on large kernels), independent runs, the
#: generator's seed in :func:`reduced_greedy_fvs`, and the gap between neighbouring labels
#: below which they are renumbered.
ANNEAL_T0 = 0.6
ANNEAL_COOLING = 0.99
ANNEAL_MOVES = 50
ANNEAL_LEVEL_MOVES = 30_000
ANNEAL_PATIENCE = 30
ANNEAL_LEVELS = 300
ANNEAL_WORK = 6_000_000
ANNEAL_RUNS = 2
ANNEAL_SEED = 0
ANNEAL_GAP = 1e-6
#: Kernels of at least this many nodes are also annealed in :func:`reduced_greedy_fvs`.
ANNEAL_FROM = 100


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


def greedy_fvs(graph: nx.DiGraph, deadline: float = math.inf) -> frozenset[int]:
    """A (not necessarily minimum) feedback vertex set by reductions and a degree heuristic.

    Repeatedly drops nodes that cannot be on a cycle, takes a self-loop or else the node with the
    largest ``in * out`` degree (the smallest on ties); then removes redundant choices (until
    ``deadline``: the set is an FVS either way).
    """
    order = list(graph)
    index = {v: i for i, v in enumerate(order)}
    succ = [[index[w] for w in graph.successors(v)] for v in order]
    loops = [i for i, v in enumerate(order) if graph.has_edge(v, v)]
    chosen = [order[i] for i in _degree_greedy(succ, order, loops)]
    result = set(chosen)
    for v in sorted(chosen, key=lambda u: graph.in_degree(u) * graph.out_degree(u)):
        if time.perf_counter() > deadline:
            break
        if is_acyclic_without(graph, result - {v}):
            result.discard(v)
    return frozenset(result)


class _Trim:
    """Degrees of the graph ``0..N-1`` (successor lists) under node removals: a removed node's
    neighbours left without an incoming or an outgoing edge are queued for removal too."""

    def __init__(self, succ: Sequence[Sequence[int]]):
        n = len(succ)
        self.succ = succ
        self.pred: list[list[int]] = [[] for _ in range(n)]
        for i, out in enumerate(succ):
            for j in out:
                self.pred[j].append(i)
        self.indeg = [len(p) for p in self.pred]
        self.outdeg = [len(o) for o in succ]
        self.alive = [True] * n

    def remove(self, i: int, todo: list[int]) -> None:
        """Remove node ``i``; queue on ``todo`` the neighbours it leaves without in or out."""
        self.alive[i] = False
        for j in self.succ[i]:
            self.indeg[j] -= 1
            if self.alive[j] and self.indeg[j] == 0:
                todo.append(j)
        for j in self.pred[i]:
            self.outdeg[j] -= 1
            if self.alive[j] and self.outdeg[j] == 0:
                todo.append(j)

    def reduce(self, todo: list[int]) -> None:
        """Remove the queued nodes and what their removal leaves without in or out."""
        while todo:
            i = todo.pop()
            if self.alive[i]:
                self.remove(i, todo)


def _degree_greedy(succ: Sequence[Sequence[int]], label: Sequence[int],
                   loops: Sequence[int] = ()) -> list[int]:
    """The nodes ``0..N-1`` (successor lists ``succ``) a degree greedy removes until no cycle is
    left: drop nodes without an incoming or an outgoing edge among the rest, take the first of
    ``loops`` still there, else the node of largest ``in * out`` degree (smallest ``label`` on
    ties). Degrees in arrays and the choice in a lazily updated heap: O(edges log nodes)."""
    n = len(succ)
    trim = _Trim(succ)
    pred, indeg, outdeg, alive = trim.pred, trim.indeg, trim.outdeg, trim.alive
    remove, reduce = trim.remove, trim.reduce
    reduce([i for i in range(n) if indeg[i] == 0 or outdeg[i] == 0])
    heap = [(-indeg[i] * outdeg[i], label[i], i) for i in range(n) if alive[i]]
    heapq.heapify(heap)
    chosen: list[int] = []
    while True:
        pick = next((i for i in loops if alive[i]), None)
        while pick is None and heap:
            key, _, i = heapq.heappop(heap)
            if not alive[i]:
                continue
            if key != -indeg[i] * outdeg[i]:
                # Degrees only fall, so a stale entry pops too early: push it back as it is now.
                heapq.heappush(heap, (-indeg[i] * outdeg[i], label[i], i))
                continue
            pick = i
        if pick is None:
            return chosen
        chosen.append(pick)
        todo: list[int] = []
        remove(pick, todo)
        reduce(todo)
        for j in {*succ[pick], *pred[pick]}:
            if alive[j]:
                heapq.heappush(heap, (-indeg[j] * outdeg[j], label[j], j))


def _short_cycles(g: nx.DiGraph, limit: int, deadline: float = math.inf) -> list[list[int]]:
    """For each node, a shortest cycle through it (BFS); at most ``limit`` distinct cycles, as
    many as ``deadline`` allows."""
    found: dict[frozenset[int], list[int]] = {}
    for v in g:
        if time.perf_counter() > deadline:
            break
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


def _cycles_upto3(g: nx.DiGraph, deadline: float) -> Iterator[list[int]]:
    """The cycles of length 1 to 3 of ``g``, each once, from its smallest node; checks the
    deadline every 64 nodes (networkx's enumeration prepares for seconds on large graphs)."""
    succ = {v: set(g.successors(v)) for v in g}
    for k, u in enumerate(sorted(g)):
        if k % 64 == 0 and time.perf_counter() > deadline:
            return
        out = succ[u]
        if u in out:
            yield [u]
        for v in sorted(w for w in out if w > u):
            if u in succ[v]:
                yield [u, v]
            for w in sorted(x for x in succ[v] if x > u and x != v):
                if u in succ[w]:
                    yield [u, v, w]


def reduce_graph(succ: dict[int, set[int]], pred: dict[int, set[int]]) -> set[int]:
    """Shrink a graph (successor and predecessor sets, changed in place) by rules that keep the
    size of a minimum FVS (Levy and Low 1988) and return the nodes the rules put into the set.

    A node with a self-loop is taken; a node without a predecessor or a successor is dropped (no
    cycle passes it); a node ``v`` with one predecessor ``u`` is merged into ``u`` (``u`` gets
    ``v``'s successors): every cycle through ``v`` passes ``u``, so a minimum FVS need not take
    ``v``; the same for one successor. An FVS of the rest plus the taken nodes is an FVS of the
    graph, and its minimum is smaller by exactly the number taken.
    """
    taken: set[int] = set()
    todo = list(succ)

    def drop(v: int) -> None:
        for w in succ.pop(v):
            if w != v:
                pred[w].discard(v)
                todo.append(w)
        for u in pred.pop(v):
            if u != v:
                succ[u].discard(v)
                todo.append(u)

    while todo:
        v = todo.pop()
        if v not in succ:
            continue
        if v in succ[v]:
            taken.add(v)
            drop(v)
        elif not succ[v] or not pred[v]:
            drop(v)
        elif len(pred[v]) == 1 or len(succ[v]) == 1:
            one_in = len(pred[v]) == 1
            (hub,) = pred[v] if one_in else succ[v]
            ins, outs = pred.pop(v), succ.pop(v)
            for w in outs:
                pred[w].discard(v)
            for u in ins:
                succ[u].discard(v)
            # The hub takes over v's edges on the other side (a self-loop when they meet).
            for w in outs if one_in else ins:
                if one_in:
                    succ[hub].add(w)
                    pred[w].add(hub)
                else:
                    succ[w].add(hub)
                    pred[hub].add(w)
                todo.append(w)
            todo.append(hub)
    return taken


def reduced_greedy_fvs(graph: nx.DiGraph) -> frozenset[int]:
    """A feedback vertex set that depends on the graph alone (no clock): per strongly connected
    component, the nodes :func:`reduce_graph` takes plus :func:`greedy_fvs` of what is left,
    improved by :func:`swap_improve`; kernels of :data:`ANNEAL_FROM` nodes or more also by
    :func:`anneal_fvs` (its generator seeded :data:`ANNEAL_SEED`), the smaller set kept. On
    scenes of 1000 objects smaller than the integer program's best in 1-5 s."""
    chosen: set[int] = set()
    for comp in nx.strongly_connected_components(graph):
        nodes = sorted(comp)
        if len(nodes) == 1:
            if graph.has_edge(nodes[0], nodes[0]):
                chosen.add(nodes[0])
            continue
        taken, succ, kernel = _kernel(graph, comp)
        best = swap_improve(succ, greedy_fvs(kernel))
        if len(succ) >= ANNEAL_FROM:
            annealed = swap_improve(succ, anneal_fvs(succ, np.random.default_rng(ANNEAL_SEED)))
            if len(annealed) < len(best):
                best = annealed
        chosen |= taken | best
    return frozenset(chosen)


def _kernel(graph: nx.DiGraph, comp: set[int]
            ) -> tuple[set[int], dict[int, set[int]], nx.DiGraph]:
    """:func:`reduce_graph` of ``graph``'s component ``comp``: the nodes it takes, the successor
    sets left and them as a graph (nodes and edges in sorted order)."""
    nodes = sorted(comp)
    succ = {v: {w for w in graph.successors(v) if w in comp} for v in nodes}
    pred = {v: {u for u in graph.predecessors(v) if u in comp} for v in nodes}
    taken = reduce_graph(succ, pred)
    kernel = nx.DiGraph()
    kernel.add_nodes_from(sorted(succ))
    kernel.add_edges_from((v, w) for v in sorted(succ) for w in sorted(succ[v]))
    return taken, succ, kernel


def disjoint_cycles(g: nx.DiGraph) -> int:
    """How many node-disjoint cycles a greedy packing finds (2-cycles first): every feedback
    vertex set holds a node of each, so a lower bound on its size without a solver."""
    left = nx.DiGraph(g)
    count = 0
    for u, v in list(left.edges()):
        if u in left and v in left and u != v and left.has_edge(v, u):
            left.remove_nodes_from((u, v))
            count += 1
    while left.number_of_nodes():
        try:
            cycle = nx.find_cycle(left)
        except nx.NetworkXNoCycle:
            break
        left.remove_nodes_from({u for u, _ in cycle})
        count += 1
    return count


def swap_improve(succ: dict[int, set[int]], fvs: frozenset[int] | set[int],
                 checks: int = SWAP_CHECKS) -> frozenset[int]:
    """A smaller FVS by swaps: for each node ``u`` outside (most ``in * out`` edges first), add
    it and drop every member within two steps of it that then lies on no cycle; kept when two
    or more go. Bounded by ``checks``, a count of cycle searches plus the nodes they visit (no
    clock): the same graph and set give the same result. On 1000-object scenes 70 -> 64 and
    111 -> 110 objects in 0.3-2 s."""
    nodes = sorted(succ)
    near: dict[int, set[int]] = {v: set() for v in nodes}
    indeg = dict.fromkeys(nodes, 0)
    for v in nodes:
        for w in succ[v]:
            near[v].add(w)
            near[w].add(v)
            indeg[w] += 1
    order = sorted(nodes, key=lambda v: (-indeg[v] * len(succ[v]), v))
    best = set(fvs)
    used = 0

    def on_cycle(v: int, removed: set[int]) -> bool:
        """Does ``v`` lie on a cycle of the graph without ``removed``? (Counts its work.)"""
        nonlocal used
        seen: set[int] = set()
        stack = [w for w in succ[v] if w not in removed]
        while stack:
            x = stack.pop()
            if x == v:
                return True
            if x not in seen:
                seen.add(x)
                stack.extend(w for w in succ[x] if w not in removed and w not in seen)
        used += len(seen)
        return False

    for _ in range(5):
        improved = False
        for u in order:
            if u in best:
                continue
            trial = best | {u}
            dropped = 0
            for v in sorted({w for x in near[u] for w in (*near[x], x)} & best):
                used += 1
                trial.discard(v)
                if on_cycle(v, trial):
                    trial.add(v)
                else:
                    dropped += 1
            if dropped >= 2:
                best, improved = trial, True
            if used > checks:
                return frozenset(best)
        if not improved:
            break
    return frozenset(best)


def anneal_fvs(succ: dict[int, set[int]], rng: np.random.Generator,
               runs: int = ANNEAL_RUNS) -> frozenset[int]:
    """A small FVS by simulated annealing over topological orders (Galinier et al. 2013): the
    kept nodes form a sequence in which every edge between them goes forward; a move inserts a
    removed node ``v`` just after its last kept predecessor (or just before its first kept
    successor) and removes the kept neighbours that would then point the wrong way. Work is
    bounded by move counts (no clock); draws only from ``rng``; the best set of ``runs``."""
    nodes = sorted(succ)
    index = {v: i for i, v in enumerate(nodes)}
    n = len(nodes)
    out_of = [[index[w] for w in sorted(succ[v]) if w != v] for v in nodes]
    into: list[list[int]] = [[] for _ in range(n)]
    for i, outs in enumerate(out_of):
        for j in outs:
            into[j].append(i)
    looped = {index[v] for v in nodes if v in succ[v]}
    best: list[int] = list(range(n))
    for _ in range(runs):
        found = _anneal_run(out_of, into, looped, rng, ANNEAL_WORK // runs)
        if len(found) < len(best):
            best = found
    return frozenset(nodes[i] for i in best)


class _Order:
    """Nodes ``0..N-1`` kept in a sequence: a sorted list of float labels (``labels``, ``seq``
    their nodes) and each node's label in ``pos`` (None when not kept). An insertion between two
    labels closer than :data:`ANNEAL_GAP` renumbers them all first (0, 1, 2, ...)."""

    def __init__(self, n: int):
        self.pos: list[float | None] = [None] * n
        self.labels: list[float] = []
        self.seq: list[int] = []

    def remove(self, v: int) -> None:
        """Take kept node ``v`` out of the sequence."""
        at = self.pos[v]
        assert at is not None
        k = bisect.bisect_left(self.labels, at)
        del self.labels[k], self.seq[k]
        self.pos[v] = None

    def insert(self, at: int, v: int) -> None:
        """Put node ``v`` at index ``at`` of the sequence (before the node now there)."""
        labels = self.labels
        before = labels[at - 1] if at > 0 else None
        after = labels[at] if at < len(labels) else None
        if before is not None and after is not None and after - before < ANNEAL_GAP:
            labels[:] = [float(i) for i in range(len(self.seq))]
            for i, u in enumerate(self.seq):
                self.pos[u] = float(i)
            new = at - 0.5
        elif before is None:
            new = 0.0 if after is None else after - 1.0
        else:
            new = before + 1.0 if after is None else (before + after) / 2
        labels.insert(at, new)
        self.seq.insert(at, v)
        self.pos[v] = new


def _anneal_run(out_of: list[list[int]], into: list[list[int]], looped: set[int],
                rng: np.random.Generator, work: int) -> list[int]:
    """One run of :func:`anneal_fvs` on nodes ``0..N-1`` of at most ``work`` moves: the removed
    nodes of its best state (the kept ones in an :class:`_Order`)."""
    n = len(out_of)
    order = _Order(n)
    pos, labels = order.pos, order.labels
    removed = [v for v in range(n) if v not in looped]
    best = [*removed, *looped]
    temp, fails, moves = ANNEAL_T0, 0, min(ANNEAL_MOVES * n, ANNEAL_LEVEL_MOVES)
    for _ in range(min(ANNEAL_LEVELS, work // max(moves, 1))):
        if fails >= ANNEAL_PATIENCE or not removed:
            break
        picks, sides, coins = rng.random(moves), rng.random(moves) < 0.5, rng.random(moves)
        improved = False
        for t in range(moves):
            if not removed:
                break
            k = int(picks[t] * len(removed))
            v = removed[k]
            if sides[t]:
                lo = max((p for u in into[v] if (p := pos[u]) is not None), default=-math.inf)
                clash = [w for w in out_of[v] if (p := pos[w]) is not None and p <= lo]
            else:
                hi = min((p for w in out_of[v] if (p := pos[w]) is not None), default=math.inf)
                clash = [u for u in into[v] if (p := pos[u]) is not None and p >= hi]
            delta = len(clash) - 1
            if delta > 0 and coins[t] >= math.exp(-delta / temp):
                continue
            removed[k] = removed[-1]
            removed.pop()
            for w in clash:
                order.remove(w)
                removed.append(w)
            # ``pos`` and ``labels`` are the order's own lists (renumbering changes them in place).
            order.insert(bisect.bisect_right(labels, lo) if sides[t]
                         else bisect.bisect_left(labels, hi), v)
            if len(removed) + len(looped) < len(best):
                best, improved = [*removed, *looped], True
        temp *= ANNEAL_COOLING
        fails = 0 if improved else fails + 1
    return best


def _lp_bound(g: nx.DiGraph, cycles: dict[frozenset[int], None], deadline: float) -> int:
    """A lower bound on the minimum FVS of ``g``: the rounded-up optimum of the linear relaxation
    over ``cycles``, to which each round adds, for every node, the lightest cycle through it under
    the current fractional solution when that cycle weighs less than 1 (Dijkstra). Any set of
    cycles gives a valid bound; the rounds only make it stronger. New cycles join ``cycles``."""
    from scipy.optimize import linprog
    from scipy.sparse import csr_array
    from scipy.sparse.csgraph import dijkstra

    nodes = sorted(g)
    pos = {v: i for i, v in enumerate(nodes)}
    n = len(nodes)
    tail = np.array([pos[u] for u, _ in g.edges], dtype=np.int64)
    head = np.array([pos[w] for _, w in g.edges], dtype=np.int64)
    best = 0.0
    for _ in range(LP_ROUNDS):
        if time.perf_counter() > deadline:
            break
        rows = list(cycles)
        a = _cycle_matrix(rows, pos)
        res = linprog(np.ones(n), A_ub=-a, b_ub=-np.ones(len(rows)), bounds=(0, 1),
                      method="highs")
        if res.status != 0:
            break
        best = max(best, float(res.fun))
        x = res.x
        # Edge weights: the head's value (plus a hair, as the graph routines drop zero weights).
        graph = csr_array((x[head] + 1e-9, (tail, head)), shape=(n, n))
        new = 0
        for lo in range(0, n, LP_SOURCES):  # sources in blocks: memory O(block x nodes)
            src = np.arange(lo, min(n, lo + LP_SOURCES))
            dist, back = dijkstra(graph, indices=src, return_predecessors=True)
            edges = np.flatnonzero((head >= lo) & (head < lo + LP_SOURCES))
            # The lightest cycle through edge tail -> head: head ~> tail, then the edge.
            weight = dist[head[edges] - lo, tail[edges]] + x[head[edges]]
            for e in edges[np.argsort(weight)][:int(np.sum(weight < 1 - 1e-6))]:
                v, u = int(head[e]), int(tail[e])
                cyc = [u]
                while cyc[-1] != v:
                    cyc.append(int(back[v - lo, cyc[-1]]))
                key = frozenset(nodes[i] for i in cyc)
                if key not in cycles:
                    cycles[key] = None
                    new += 1
        if new == 0:
            break
    return math.ceil(best - 1e-6)


def _cycle_matrix(rows: Sequence[frozenset[int]], pos: dict[int, int]) -> Any:
    """The 0/1 matrix (sparse) of which node lies on which cycle."""
    from scipy.sparse import csr_array

    cols = [pos[v] for c in rows for v in sorted(c, key=pos.__getitem__)]
    ptr = np.cumsum([0] + [len(c) for c in rows])
    return csr_array((np.ones(len(cols)), np.array(cols, dtype=np.int64), ptr),
                     shape=(len(rows), len(pos)))


def _exact_scc(g: nx.DiGraph, deadline: float, relax: bool = False
               ) -> tuple[frozenset[int], int, bool]:
    """Minimum FVS of one strongly connected graph: (set, lower bound, optimal); ``relax``: the
    relaxation's bound first (:func:`_lp_bound`, a share of the time)."""
    from scipy.optimize import Bounds, LinearConstraint, milp

    nodes = sorted(g)
    pos = {v: i for i, v in enumerate(nodes)}
    cycles: dict[frozenset[int], None] = {}
    # Large components can take longer than the budget in these preparations: each checks the
    # deadline (a cut-short search keeps lower bound 1 and the greedy set, both valid).
    short = (nx.simple_cycles(g, length_bound=3) if len(nodes) <= LARGE_SCC
             else _cycles_upto3(g, deadline))
    for k, c in enumerate(short):
        cycles[frozenset(c)] = None
        if len(cycles) > 20000 or (k % 256 == 0 and time.perf_counter() > deadline):
            break
    for c in _short_cycles(g, 10 * len(nodes), deadline):
        cycles[frozenset(c)] = None
    lower = 1
    best = greedy_fvs(g, deadline)
    if relax and len(best) > 1:
        # Large programs may not finish: the relaxation's bound first, with a share of the time.
        now = time.perf_counter()
        # Its cycles stay its own: seeding the programs with them made them slower.
        lower = max(lower, _lp_bound(g, dict(cycles), now + LP_SHARE * (deadline - now)))
    while True:
        remaining = deadline - time.perf_counter()
        if remaining <= 0:
            break
        res = milp(
            c=np.ones(len(nodes)),
            constraints=[LinearConstraint(_cycle_matrix(list(cycles), pos), lb=1, ub=np.inf)],
            integrality=np.ones(len(nodes)),
            bounds=Bounds(0, 1),
            options={"time_limit": max(0.01, remaining)},
        )
        dual = getattr(res, "mip_dual_bound", None)
        if res.status != 0 and dual is not None and math.isfinite(dual):
            # Cut short: the solver's proven bound for the cycles known so far still holds.
            lower = max(lower, math.ceil(float(dual) - 1e-6))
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
        if len(comp) < REDUCE_FROM:
            chosen, lb, opt = _exact_scc(nx.DiGraph(sub), deadline)
            nodes |= chosen
            lower += lb
            optimal &= opt
        else:
            taken, _, kernel = _kernel(graph, comp)
            nodes |= taken
            lower += len(taken)
            for c in nx.strongly_connected_components(kernel):
                if len(c) > 1:
                    chosen, lb, opt = _exact_scc(nx.DiGraph(kernel.subgraph(c)), deadline, True)
                    nodes |= chosen
                    lower += lb
                    optimal &= opt
    return FVS(frozenset(nodes), lower, optimal)


# ---- small graphs as bit sets -------------------------------------------------------------------

def _core(out: Sequence[int], nodes: int) -> int:
    """The nodes of ``nodes`` left after repeatedly dropping those without an incoming or an
    outgoing edge inside the set (no cycle passes through them)."""
    while True:
        incoming = 0
        x = nodes
        while x:
            low = x & -x
            incoming |= out[low.bit_length() - 1]
            x ^= low
        incoming &= nodes
        keep = 0
        x = nodes
        while x:
            low = x & -x
            if incoming & low and out[low.bit_length() - 1] & nodes:
                keep |= low
            x ^= low
        if keep == nodes:
            return nodes
        nodes = keep


def _cycle(out: Sequence[int], core: int) -> int:
    """A cycle (bit set) inside ``core``, a non-empty set in which every node has an edge into
    the set and one from it: the shortest through the first node of ``core`` that lies on one
    (``core`` itself, which every FVS meets too, if there were none)."""
    for s in _bits(core):
        parent = {s: -1}
        frontier = [s]
        while frontier:
            nxt = []
            for v in frontier:
                succ = out[v] & core
                if succ >> s & 1:
                    cyc = 0
                    while v >= 0:
                        cyc |= 1 << v
                        v = parent[v]
                    return cyc
                for w in _bits(succ):
                    if w not in parent:
                        parent[w] = v
                        nxt.append(w)
            frontier = nxt
    return core


def _bits(x: int) -> list[int]:
    out = []
    while x:
        low = x & -x
        out.append(low.bit_length() - 1)
        x ^= low
    return out


def fvs_bits(out: Sequence[int], nodes: int, budget: int = EXACT_FVS_CHECKS) -> int:
    """A feedback vertex set (bit set) of the graph ``out`` (bit sets) restricted to ``nodes``:
    minimum when it is found within ``budget`` acyclicity checks (all sets of one size are
    tried before the next size), else greedy (largest ``in * out`` degree first).

    Cached: the walks and the candidate search ask for the same small graphs again and again.
    """
    return _fvs_bits(tuple(out), nodes, budget)[0]


def fvs_lower_bound(out: Sequence[int], nodes: int, budget: int) -> int:
    """A proven lower bound on the minimum FVS size of ``out`` restricted to ``nodes``: the
    minimum itself when the search of :func:`fvs_bits` ends within ``budget``, else the first
    size it could not try in full (every smaller set was tried and is no FVS)."""
    return _fvs_bits(tuple(out), nodes, budget)[1]


def cycle_core(out: Sequence[int], nodes: int) -> int:
    """The nodes of ``nodes`` that can lie on a cycle (bit set; see :func:`fvs_bits`)."""
    return _core(out, nodes)


@functools.lru_cache(maxsize=1 << 16)
def _fvs_bits(out: tuple[int, ...], nodes: int, budget: int) -> tuple[int, int]:
    """``(set, lower bound)`` for :func:`fvs_bits` and :func:`fvs_lower_bound`."""
    core = _core(out, nodes)
    if not core:
        return 0, 0
    members = [1 << v for v in _bits(core)]
    # Cycles seen so far: a set that misses one of them cannot be an FVS, so it is skipped
    # without an acyclicity check (the sets still come in the same order, and the budget
    # counts them all, so the answer is that of trying every one).
    cycles = [_cycle(out, core)]
    checks = 0
    lower = len(members)
    for size in range(1, len(members) + 1):
        count = math.comb(len(members), size)
        if checks + count > budget:
            lower = size
            break
        checks += count
        for combo in itertools.combinations(members, size):
            mask = sum(combo)
            if not all(c & mask for c in cycles):
                continue
            left = _core(out, core & ~mask)
            if not left:
                return mask, size
            cycles.append(_cycle(out, left))
    chosen = 0
    if core.bit_count() > LARGE_CORE:
        # The same choices as the loop below, in O(edges log nodes) instead of O(nodes^2).
        live = _bits(core)
        where = {v: i for i, v in enumerate(live)}
        succ = [[where[w] for w in _bits(out[v] & core)] for v in live]
        for i in _degree_greedy(succ, live):
            chosen |= 1 << live[i]
        return chosen, lower
    while core:
        live = _bits(core)
        indeg = dict.fromkeys(live, 0)
        for u in live:  # O(edges), not O(nodes^2): large scenes have components of thousands
            for v in _bits(out[u] & core):
                indeg[v] += 1
        best = max(live, key=lambda v: ((out[v] & core).bit_count() * indeg[v], -v))
        chosen |= 1 << best
        core = _core(out, core & ~(1 << best))
    return chosen, lower


def large_core_fvs(succ: Sequence[Sequence[int]], budget: int) -> list[int] | None:
    """What :func:`fvs_bits` with ``budget`` returns for the graph ``0..N-1`` (successor lists
    ``succ``, all nodes), as node indices, when its cycle core has more than ``budget`` and
    :data:`LARGE_CORE` nodes: then not even the single nodes fit the budget and the answer is
    the degree greedy (:func:`_degree_greedy`), found here in O(edges log nodes) from the lists
    without building bit sets. None when the core is smaller (ask :func:`fvs_bits`)."""
    n = len(succ)
    trim = _Trim(succ)
    trim.reduce([i for i in range(n) if trim.indeg[i] == 0 or trim.outdeg[i] == 0])
    left = sum(trim.alive)
    if left <= max(budget, LARGE_CORE):
        return None
    return _degree_greedy(succ, range(n))


def fvs_size(out: Sequence[int], nodes: int) -> int:
    """Size of :func:`fvs_bits`."""
    return fvs_bits(out, nodes).bit_count()
