"""The exact planner: fewest actions, then shortest tool path, over a stated candidate set.

Optimality is claimed over the candidate set only (``Status.OPTIMAL`` says so); the search, its
bounds and its incumbents are described in docs/exact.md.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from rearrange.params import check, param
from rearrange.planners.common import Move, failed, solved
from rearrange.planners.exact.candidates import candidate_set
from rearrange.planners.exact.search import EPS, Search, _Stopped
from rearrange.result import Result, Status
from rearrange.scene import Scene
from rearrange.simulate import at_pose
from rearrange.stop import Stop

NAME = "exact"
#: Objects a scene may have: arrangements and dependency graphs are bit masks in int64 arrays.
MAX_OBJECTS = 62


@dataclass(frozen=True)
class Params:
    """Parameters of the exact planner (the candidate set is this module's, not the paper's).

    - ``grid``: buffer grid cells per workspace axis (cell centres, at start and goal headings);
    - ``samples``: seeded buffer poses per object drawn around its goal (sigma ``min_dim``, the
      paper's mutation distribution, section 2.3), kept when free among the starts or among the
      goals of the others;
    - ``max_actions``: give up deepening beyond this many actions (None: until solved, proven
      infeasible over the candidate set, or stopped); a dive's longer plan is still returned;
    - ``seed_share``: share of the time budget (at most ``seed_time`` seconds) given first to
      the ``dependency`` planner, whose plan's buffer poses join the candidate set; 0 turns it
      off. The run is capped at ``seed_iterations`` iterations and, without a time limit, by
      nothing else (same seed, same candidate set on any machine; ``info["seed"]["by_clock"]``
      says when a time limit ended it). docs/exact.md, "Candidate set".

    The defaults were chosen on the bundled example and generated scenes (``docs/exact.md``):
    dense goal-side samples find the short detours (8 actions, path 971.92 on the example without
    the seed plan, 962.83 with it, where
    a 12 x 12 grid with 16 samples gives 1089.33), a coarse grid covers the rest.
    """

    grid: int = param(10, ge=1)
    samples: int = param(64, ge=0)
    max_actions: int | None = param(None, kind=int, ge=0, optional=True)
    seed_share: float = param(0.25, ge=0, lt=1)
    seed_time: float = param(5.0, gt=0)
    seed_iterations: int = param(200, ge=1)

    def __post_init__(self) -> None:
        check(self)


def _moves(search: Search) -> list[Move]:
    assert search.best_moves is not None
    return [(k, tuple(search.cands.poses[k][loc])) for k, loc in search.best_moves]


def _seed_plan(scene: Scene, stop: Stop, rng: np.random.Generator,
               params: Params) -> dict[str, Any] | None:
    """The ``dependency`` planner's plan within ``seed_share`` of the budget and
    ``seed_iterations`` iterations (``Params``): ``{"moves", "path", "time_s", "iterations",
    "by_clock"}`` (no moves when it found none); its generator is derived from ``rng`` without
    advancing it, so the rest of the candidate set is drawn as without a seed."""
    from rearrange.planners import dependency
    from rearrange.stop import AnyOf, MaxIterations, MaxRuntime, remaining

    left = remaining(stop)
    # Without a time limit the run is bounded by its iteration cap and patience only, so the
    # same seed gives the same candidate set on any machine.
    budget = math.inf if not math.isfinite(left) else min(params.seed_time,
                                                           params.seed_share * left)
    if budget <= 0:
        return None
    child = np.random.default_rng(rng.bit_generator.seed_seq.spawn(1)[0])  # type: ignore[attr-defined]
    t0 = time.perf_counter()
    cap: list[Stop] = [MaxIterations(params.seed_iterations)]
    if math.isfinite(budget):
        cap.append(MaxRuntime(budget))
    res = dependency.plan(scene, AnyOf(cap), child, dependency.Params())
    elapsed = time.perf_counter() - t0
    # The loop ends by its patience or the cap, or else by the clock (then it may differ).
    by_clock = res.iterations < params.seed_iterations and elapsed >= budget
    facts = {"time_s": elapsed, "iterations": res.iterations, "by_clock": by_clock}
    if res.plan is None or not res.status.solved:
        return {"moves": [], "path": math.inf, **facts}
    index = scene.index
    moves = [(index[a.object], a.place.as_tuple()) for a in res.plan.actions]
    return {"moves": moves, "path": float(res.cost), **facts}


def plan(scene: Scene, stop: Stop, rng: np.random.Generator, params: Params) -> Result:
    """Fewest actions, then shortest path, over the candidate set (see the module doc)."""
    # A time limit's clock starts at the first call: start it now, so that building the
    # candidate set counts against the budget.
    stop(math.inf)
    if scene.n > MAX_OBJECTS:
        return failed(f"exact: at most {MAX_OBJECTS} objects (this scene has {scene.n})",
                      Status.UNSUPPORTED)
    if not scene.misplaced.any():
        info0: dict[str, Any] = {
            "candidates": {"count": 0, "per_object": [0] * scene.n,
                           "how": "none needed: every object is at its goal"},
            "action_bound": 0, "lower_bound_actions": 0, "lower_bound_path": 0.0,
            "expansions": 0, "depth": 0, "proven": True, "infeasible_over_candidates": False,
        }
        return solved(scene, [], NAME, params, Status.OPTIMAL,
                      message="optimal: every object is already at its goal", info=info0)
    seed = _seed_plan(scene, stop, rng, params) if params.seed_share > 0 else None
    extra: dict[int, list[tuple[float, float, float]]] = {}
    for k, p in (seed or {}).get("moves", []):
        if not at_pose(np.asarray(p), scene.objects[k].goal.as_tuple()):
            extra.setdefault(k, []).append(p)
    cands = candidate_set(scene, params, rng, extra)
    s = Search(scene, cands, stop)
    start = list(cands.start)
    root_bound = s.action_bound(start)
    info: dict[str, Any] = {
        "candidates": {"count": cands.count, "per_object": list(cands.buffers), "how": cands.how},
        "action_bound": root_bound,
    }
    s.dive()
    info["dive"] = ({"actions": s.best_actions, "path": s.best_cost}
                    if s.best_moves is not None else None)
    depth = root_bound
    proven = False
    exhausted = False
    bound_path = s.path_bound(start, depth)
    deepening = False
    try:
        if s.best_moves is None:
            exhausted = s.probe()
            info["probe"] = ({"actions": s.best_actions, "path": s.best_cost}
                             if s.best_moves is not None else None)
        deepening = not exhausted
        # With an incumbent of U actions the deepening ends at depth U at the latest.
        while deepening and (params.max_actions is None or depth <= params.max_actions):
            s.search(depth)
            if s.best_actions <= depth:
                proven = True
                break
            depth += 1
        bound_path = s.best_cost if proven else min(
            s.path_bound(start, depth), s.path_bound(start, depth + 1))
    except _Stopped as stopped:
        # The bound of the interrupted depth covers plans of that many actions; longer plans
        # are covered by the root bound one action up (it only grows with more actions).
        if not deepening:
            bound_path = min(s.path_bound(start, depth), s.path_bound(start, depth + 1))
        elif s.best_actions <= depth:
            bound_path = min(stopped.bound, s.best_cost)
        else:
            bound_path = min(stopped.bound, s.path_bound(start, depth + 1))
    info.update({
        "lower_bound_actions": depth if not exhausted else None,
        "lower_bound_path": bound_path if not exhausted else None,
        "expansions": s.expansions,
        "depth": depth,
        "proven": proven,
        "infeasible_over_candidates": exhausted,
    })
    if proven:
        status = Status.OPTIMAL
        msg = (f"optimal over the candidate set ({cands.count} buffer candidates): "
               f"{s.best_actions} actions, path {s.best_cost:.2f}")
    else:
        status = Status.FEASIBLE
        msg = (f"stopped: best {s.best_actions} actions, path {s.best_cost:.2f}; proven over the "
               f"candidate set: actions >= {depth}, path >= {bound_path:.2f} for the "
               "fewest-action plan")
    if seed is not None:
        info["seed"] = {"planner": "dependency", "actions": len(seed["moves"]),
                        "path": seed["path"], "time_s": seed["time_s"],
                        "iterations": seed["iterations"], "by_clock": seed["by_clock"]}
    if seed and seed["moves"] and (s.best_moves is None or (len(seed["moves"]), seed["path"])
                                   < (s.best_actions, s.best_cost - EPS)):
        # Stopped before the search matched the seed plan (its poses are candidates, so a
        # finished search never ends worse): the better plan is returned, as found.
        return solved(scene, seed["moves"], NAME, params, Status.FEASIBLE,
                      message=f"stopped before matching the dependency planner's plan: "
                              f"{len(seed['moves'])} actions, path {seed['path']:.2f}; proven "
                              f"over the candidate set: actions >= {depth}",
                      iterations=s.expansions, stats=s.stats, info=info)
    if s.best_moves is None:
        why = ("no plan exists over the candidate set (exhaustive search)" if exhausted else
               f"no plan found; none has fewer than {depth} actions over the candidate set")
        return failed(why, iterations=s.expansions, stats=s.stats, info=info)
    result = solved(scene, _moves(s), NAME, params, status, message=msg,
                    iterations=s.expansions, stats=s.stats, info=info)
    if proven and result.plan is not None:
        # The same number the plan's metrics give (the search sums the path in another order).
        info["lower_bound_path"] = result.cost
    return result
