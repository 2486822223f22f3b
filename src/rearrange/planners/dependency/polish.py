"""Post-optimisation of a finished schedule's order (docs/dependency.md, "Polish").

The moves of a schedule, their pick and place poses kept, are a precedence-constrained
pickup-and-delivery tour: each move picks at one point and delivers at another, the loaded
travel is fixed, and the empty travel from each delivery to the next pickup is what an order
changes. The precedences are the schedule's order constraints
(:func:`~rearrange.planners.dependency.schedule.constraints`: each object's moves in sequence,
and of two conflicting stays the one that ends first in the given schedule ends first), so every
order that respects them is valid.

:func:`polish` solves that tour with OR-Tools' routing solver (extra ``exact``: guided local
search from the given order, the precedences as constraints on a position dimension, a fixed
number of solutions so the same input gives the same order) and, without OR-Tools, with the
pure-Python Or-opt and 2-opt of :mod:`rearrange.planners.tour`. The result is checked by the
simulator and returned only when valid and shorter; the number of moves never changes.
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rearrange.planners import tour
from rearrange.planners.common import build_plan
from rearrange.planners.dependency.instance import Instance, Move
from rearrange.planners.dependency.schedule import constraints, path_length, timeline
from rearrange.simulate import simulate

#: Schedules of at most this many moves are left alone: the planner orders them exactly.
MIN_MOVES = 13
#: Solutions the routing search may find before it stops (its only limit besides the deadline).
SOLUTIONS = 30
#: Integer scale of the routing costs: the longest empty leg becomes this many units.
SCALE = 1_000_000

_CACHE: weakref.WeakKeyDictionary[Instance, dict[tuple[Move, ...], tuple[Move, ...]]] = (
    weakref.WeakKeyDictionary())


def polish(inst: Instance, moves: Sequence[Move], deadline: float,
           solutions: int = SOLUTIONS, use_ortools: bool = True) -> list[Move]:
    """``moves`` in the shortest order found under their order constraints (module docstring),
    or ``moves`` themselves when nothing shorter and valid is found or ``deadline``
    (``time.perf_counter()``) passes before the search ends (so the same input always gives the
    same output or none)."""
    moves = list(moves)
    if len(moves) < MIN_MOVES or time.perf_counter() >= deadline:
        return moves
    key = tuple(moves)
    known = _CACHE.setdefault(inst, {})
    if key in known:
        return list(known[key])
    cons = constraints(inst, moves)
    if cons is None:
        return moves
    tl = timeline(inst, moves)
    prob = tour.Problem.from_points(tl.pick, tl.place, inst.home, inst.home, cons)
    order: Sequence[int] | None = None
    if use_ortools:
        try:
            order = _route(prob, deadline, solutions)
        except ImportError:
            order = None
    if order is None:
        order = tour.local_search(prob, tuple(range(len(moves))),
                                  max(deadline - time.perf_counter(), 0.0)).order
    if time.perf_counter() >= deadline:
        return moves  # cut short by the clock: what it found depends on the machine
    out = [moves[t] for t in order]
    if not (prob.feasible(order) and path_length(inst, out) < path_length(inst, moves) - 1e-9):
        out = moves
    else:
        scene = inst.scene
        if simulate(scene, build_plan(scene, out, "dependency").actions).failure is not None:
            out = moves
    if time.perf_counter() < deadline:
        if len(known) > 500:
            known.clear()
        known[key] = tuple(out)
    return out


def _route(prob: tour.Problem, deadline: float, solutions: int) -> list[int] | None:
    """OR-Tools' guided local search on ``prob`` from the identity order: the best order it
    finds, or None when it finds none. Raises ImportError without OR-Tools."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    n = prob.n
    # Node 0 is the depot (origin and destination); node t + 1 is item t.
    cost = np.zeros((n + 1, n + 1))
    cost[1:, 1:] = prob.cost[:n, :n]
    cost[0, 1:] = prob.cost[n, :n]
    cost[1:, 0] = prob.cost[:n, n + 1]
    top = float(cost.max())
    ints: NDArray[np.int64] = np.rint(cost * (SCALE / top if top > 0 else 1.0)).astype(np.int64)
    manager = pywrapcp.RoutingIndexManager(n + 1, 1, 0)
    routing = pywrapcp.RoutingModel(manager)
    arc = routing.RegisterTransitMatrix(ints.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(arc)
    step = routing.RegisterUnaryTransitCallback(lambda _index: 1)
    routing.AddDimension(step, 0, n + 1, True, "position")
    position = routing.GetDimensionOrDie("position")
    solver = routing.solver()
    for a, b in zip(*np.nonzero(prob.prec), strict=True):
        solver.Add(position.CumulVar(manager.NodeToIndex(int(a) + 1))
                   < position.CumulVar(manager.NodeToIndex(int(b) + 1)))
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH)
    params.solution_limit = solutions
    left = deadline - time.perf_counter()
    if left <= 0:
        return None
    params.time_limit.FromMicroseconds(max(int(left * 1e6), 1))
    routing.CloseModelWithParameters(params)
    start = routing.ReadAssignmentFromRoutes([[manager.NodeToIndex(t + 1) for t in range(n)]],
                                             True)
    if start is None:
        return None
    found = routing.SolveFromAssignmentWithParameters(start, params)
    if found is None:
        return None
    order = []
    index = found.Value(routing.NextVar(routing.Start(0)))
    while not routing.IsEnd(index):
        order.append(manager.IndexToNode(index) - 1)
        index = found.Value(routing.NextVar(index))
    return order
