"""The dependency planner: fewest actions first, shortest tool path second, anytime.

After TRLB (Gao et al., ICRA 2022) and beyond it; the design is in docs/dependency.md:
the dependency graph and a minimum FVS as the buffer set (``bounds``), a first plan at once
(:func:`_first_plan`), constructions in both directions (:mod:`.walk`), improvement of every new
plan (:mod:`.operators`), the anytime loop below (randomised constructions, re-planned windows,
iterated local search), and for crowded scenes the proof of infeasibility and the tight and
candidate searches (:mod:`.tight`, :mod:`.search`). Every plan kept is checked by the simulator;
same seed, same plan for the same number of completed iterations (docs/dependency.md, section 4).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import networkx as nx
import numpy as np

from rearrange.bounds import FVS, minimum_fvs
from rearrange.bounds.fvs import fvs_lower_bound, reduced_greedy_fvs
from rearrange.params import check, param, part
from rearrange.planners.common import build_plan, failed, solved
from rearrange.planners.dependency.instance import Instance, Move, placeable
from rearrange.planners.dependency.oneshot import DENSE, one_shot, shifts_apply
from rearrange.planners.dependency.operators import (
    collapse,
    merge_visits,
    perturb,
    relocate,
    reorder,
    sample_around,
)
from rearrange.planners.dependency.polish import polish
from rearrange.planners.dependency.reverse import reversed_scene
from rearrange.planners.dependency.schedule import cost_key, timeline
from rearrange.planners.dependency.search import candidates, infeasible_message, search
from rearrange.planners.dependency.tight import rescue
from rearrange.planners.dependency.walk import (
    WALK_FVS_CHECKS,
    BuildParams,
    Walk,
    beam,
    construct,
    small_fvs,
)
from rearrange.result import Result, Status
from rearrange.scene import Scene
from rearrange.simulate import simulate
from rearrange.stop import Stop, notify, remaining

NAME = "dependency"
#: Components of the start graph above this size get the first plan's buffer set from
#: :func:`~rearrange.bounds.fvs.reduced_greedy_fvs` when it is smaller
#: (:func:`_small_fvs_per_component`).
FIRST_REDUCED_FROM = 100


@dataclass(frozen=True)
class Params:
    """Parameters of the dependency planner (our own; TRLB, ICRA 2022, fixes none of these).

    - ``fvs_time``: seconds for the exact minimum feedback vertex set (at most a fifth of the
      time limit); a search that needs them all is not trusted (:func:`_buffer_set`).
    - ``build``: the constructions' parameters (:class:`~rearrange.planners.dependency.walk.
      BuildParams`); its ``samples`` also sets the relocations' candidate count, its ``noise``
      is that of the randomised constructions (the first ones have none).
    - ``reverse``: also construct plans of the reversed scene.
    - ``patience``: iterations without improvement that end the loop before the time limit.
    - ``kick``: random single-move relocations per iterated-local-search kick.
    - ``beam_width``: walks kept per level of the beam constructions (three branches each).
    - ``search_objects``: the candidate search runs only for at most this many misplaced objects.
    - ``search_candidates``: sampled buffer poses per object in the candidate search.
    - ``search_grid``: grid cells per workspace axis whose centres are candidates too.
    - ``max_time``: seconds the planner allows itself when ``stop`` has no time limit.
    - ``first_grace``: seconds the first, quick construction may run past the time limit (a
      first plan is worth a short overrun; docs/dependency.md, "A first plan at once").
    - ``polish``: OR-Tools routing solutions for the final order (:mod:`.polish`; 0: off).
    """

    fvs_time: float = param(1.0, gt=0)
    build: BuildParams = part(BuildParams, noise=0.4)
    reverse: bool = param(True)
    patience: int = param(40, ge=1)
    kick: int = param(3, ge=0)
    beam_width: int = param(4, ge=1)
    search_objects: int = param(12, ge=0)
    search_candidates: int = param(48, ge=1)
    search_grid: int = param(10, ge=1)
    max_time: float = param(30.0, gt=0)
    first_grace: float = param(5.0, ge=0)
    polish: int = param(0, ge=0)

    def __post_init__(self) -> None:
        check(self)


def backwards(inst: Instance, moves: list[Move]) -> list[Move]:
    """The moves of a plan of the reversed scene ``inst``, run backwards: each move becomes
    "put the object back where it was picked", in reverse order."""
    tl = timeline(inst, moves)
    return [(int(tl.obj[t]), (float(tl.pick[t, 0]), float(tl.pick[t, 1]), float(tl.pick[t, 2])))
            for t in range(len(moves) - 1, -1, -1)]


class _Best:
    """The best schedule so far (lexicographic: actions, then path). ``stop`` hears of each
    one better than everything reported before (``heard``, shared between instances)."""

    def __init__(self, inst: Instance, stop: Stop, heard: list[tuple[int, float]]):
        self.inst = inst
        self.stop = stop
        self.heard = heard
        self.moves: list[Move] | None = None
        self.key: tuple[int, float] = (10**9, math.inf)
        self.rejected = 0

    @property
    def cost(self) -> float:
        """The path of the best plan (what ``Result.cost`` reports; infinite before one)."""
        return math.inf if self.moves is None else self.key[1]

    def offer(self, moves: list[Move]) -> bool:
        """Keep ``moves`` when better and valid (checked by the simulator, so a flaw in any
        step can never replace a valid plan); True when kept."""
        key = cost_key(self.inst, moves)
        if _better(key, self.key):
            scene = self.inst.scene
            found = build_plan(scene, moves, NAME)
            if simulate(scene, found.actions).failure is not None:
                self.rejected += 1
                return False
            self.moves, self.key = list(moves), key
            if _better(key, self.heard[0]):
                self.heard[0] = key
                notify(self.stop, found)
            return True
        return False


def _better(a: tuple[int, float], b: tuple[int, float]) -> bool:
    return a[0] < b[0] or (a[0] == b[0] and a[1] < b[1] - 1e-9)


def improve(inst: Instance, moves: list[Move], rng: np.random.Generator, params: Params,
            deadline: float) -> list[Move]:
    """Merge and drop buffer visits, reorder, relocate, drop, reorder (module docstring,
    step 4); never worse."""
    best = list(moves)
    if time.perf_counter() >= deadline:
        return best
    key = cost_key(inst, best)
    cur = merge_visits(inst, best, rng, params.build.samples // 2)
    cur = collapse(inst, cur, deadline)
    ordered: list[Move] | None = None
    for step in ("reorder", "relocate", "collapse", "reorder"):
        left = deadline - time.perf_counter()
        if left <= 0:
            break
        if step == "reorder":
            if cur == ordered:
                continue  # relocate and collapse changed nothing: already in its best order
            cur = reorder(inst, cur, left)
            ordered = list(cur)
        elif step == "relocate":
            # Small plans can afford a finer search for each buffer pose.
            cur = relocate(inst, cur, rng,
                           params.build.samples * (4 if len(cur) <= 20 else 1) // 2)
        else:
            cur = collapse(inst, cur, deadline)
        k2 = cost_key(inst, cur)
        if k2 < key:
            best, key = list(cur), k2
    return best


def plan(scene: Scene, stop: Stop, rng: np.random.Generator, params: Params) -> Result:
    """Plan ``scene`` (module docstring). FEASIBLE with the best plan; INFEASIBLE when the
    reachable-regions proof holds (docs/reach.md); else NO_PLAN (with
    ``info["infeasible_over_candidates"]`` when the exhaustive candidate search ran out of
    states)."""
    t0 = time.perf_counter()
    left = _remaining(stop)
    budget = left if math.isfinite(left) else params.max_time
    deadline = t0 + budget
    inst = Instance(scene)
    m = len(inst.misplaced)
    if m == 0:
        return solved(scene, [], NAME, params, status=Status.OPTIMAL, iterations=0)
    # The first plan is kept apart from the loop's (whose course is then that of a run
    # without it) and returned when the loop found nothing better.
    heard: list[tuple[int, float]] = [(10**9, math.inf)]
    first = _Best(inst, stop, heard)
    info: dict[str, object] = {}
    # The reversed scene is built only when the first plan needs it (most first walks of the
    # scene itself succeed), else after it.
    made: list[Instance] = []
    proof = _first_plan(inst, scene, params.reverse, made, rng, params, first, deadline, info)
    if proof is not None:
        proof.info = {**info, **proof.info}
        return proof
    if first.moves is not None and time.perf_counter() >= deadline:
        info["cut_short"] = True  # the first plan's improvement may have been cut: as below
    rinst = (made[0] if made else Instance(reversed_scene(scene))) if params.reverse else None
    # What the first plan left of the budget bounds the integer program (large scenes).
    fvs_time = max(0.0, min(params.fvs_time, budget / 5, deadline - time.perf_counter()))
    fvs, plan_set, bound = _buffer_set(inst, fvs_time)
    # The smallest set known (a cut search's may be larger than the clock-free one), proven
    # minimum when it meets the proven bound.
    smallest = plan_set if len(plan_set) < len(fvs.nodes) else fvs.nodes
    info.update({"action_bound": m + fvs.lower_bound, "fvs": sorted(smallest),
                 "fvs_optimal": fvs.optimal or len(smallest) == fvs.lower_bound})
    if plan_set is not fvs.nodes:
        info["fvs_cut"] = True
    bound += m
    directions = [(inst, plan_set, False)]
    if rinst is not None:
        rfvs, rplan, _ = _buffer_set(rinst, fvs_time)
        info["reverse_fvs_optimal"] = rfvs.optimal
        if rplan is not rfvs.nodes:
            info["reverse_fvs_cut"] = True
        directions.append((rinst, rplan, True))
    best = _Best(inst, stop, heard)
    stats: list[dict[str, float]] = []
    reasons: list[str] = []
    idle = 0
    iteration = 0
    searched = False
    while True:
        if stop(best.cost) or time.perf_counter() >= deadline:
            break
        improved = False
        before = (best.moves, best.key)
        d_inst, d_plan, rev = directions[iteration % len(directions)]
        if best.moves is None and first.moves is not None and iteration >= 2 * len(directions):
            # The loop's own constructions failed: it improves the first plan instead.
            best.offer(first.moves)
        kind = _kind(iteration, len(directions), best.moves is not None,
                     best.moves is not None and len(best.moves) > bound)
        if best.moves is None and not searched and iteration >= 2 * len(directions):
            searched = True
            found = rescue(inst, rng, deadline)
            if found is None and m <= params.search_objects:
                found = _search(inst, rng, params, deadline, reasons)
            if found is not None:
                if isinstance(found, Result):
                    found.stats, found.iterations = stats, iteration + 1
                    found.info = {**info, **found.info, "iterations": iteration + 1}
                    return found
                improved = best.offer(improve(inst, found, rng, params, deadline))
        elif kind == "kick" and best.moves is not None:
            kicked = perturb(inst, best.moves, rng, params.kick)
            kicked = relocate(inst, kicked, rng, params.build.samples // 2)
            improved = best.offer(improve(inst, kicked, rng, params, deadline))
        elif kind == "window" and best.moves is not None:
            cut = int(rng.integers(0, len(best.moves)))
            bp = params.build
            moves, _ = construct(inst, (), rng, bp, deadline, prefix=best.moves[:cut])
            if moves is not None:
                improved = best.offer(improve(inst, moves, rng, params, deadline))
        else:
            bp = (params.build if iteration >= len(directions)
                  else dataclasses.replace(params.build, noise=0.0))
            if kind == "beam":
                moves, why = beam(d_inst, d_plan, rng, bp, params.beam_width, 3, deadline)
            else:
                moves, why = construct(d_inst, d_plan, rng, bp, deadline)
            if moves is None:
                reasons.append(("reversed scene: " if rev else "") + why)
            else:
                if rev:
                    moves = backwards(d_inst, moves)
                improved = best.offer(improve(inst, moves, rng, params, deadline))
        if time.perf_counter() >= deadline:
            # The clock ran out during this iteration, so its steps may have been cut short:
            # its outcome is dropped and the result is that of the completed iterations, which
            # the same seed with ``iterations`` = their number reproduces exactly. Only a first
            # plan is kept from such an iteration (anything beats none); it is not counted, and
            # ``info["cut_short"]`` says that no iteration count reproduces it.
            if before[0] is not None:
                best.moves, best.key = before
            elif best.moves is not None:
                info["cut_short"] = True
            break
        iteration += 1
        idle = 0 if improved else idle + 1
        stats.append({"iteration": float(iteration), "best": best.cost,
                      "actions": float(best.key[0]) if best.moves else math.inf,
                      "path": best.key[1]})
        if best.moves is not None and idle >= params.patience:
            break
    info["iterations"] = iteration
    info["rejected_invalid"] = best.rejected + first.rejected
    if first.moves is not None and _better(first.key, best.key):
        best = first
        info["from_first_plan"] = True
    if best.moves is not None and params.polish:  # time to spare: post-optimise (.polish)
        best.offer(polish(inst, best.moves, deadline, params.polish))
    if best.moves is None:
        why = _reason(no_first_move(inst, rng, params.build.samples), reasons)
        return failed(why, Status.NO_PLAN, iterations=iteration, stats=stats, info=info)
    res = solved(scene, best.moves, NAME, params, iterations=iteration, stats=stats, info=info)
    return res


def _first_plan(inst: Instance, scene: Scene, reverse: bool, made: list[Instance],
                rng: np.random.Generator, params: Params, best: _Best, deadline: float,
                info: dict[str, object]) -> Result | None:
    """A first valid plan at once: on crowded scenes (density >= :data:`.oneshot.DENSE`) the
    one-shot construction first (:func:`.oneshot.one_shot`, with exact shifts first where
    :func:`.oneshot.shifts_apply`; its own spawned generator; its plan goes on the anytime
    stream and is kept when nothing below beats it); then, as without it, a deterministic walk
    on a small FVS of the start graph (:func:`small_fvs` per component: no integer program), of
    the scene and else of the reversed scene (with ``reverse``: its instance is built here when
    needed and appended to ``made``), else (when less than ``first_grace`` seconds are left)
    the loop's rescue and candidate search, together at most ``first_grace`` seconds past
    ``deadline`` (none past it when the one-shot has a plan); then one improvement pass within
    ``deadline``, before the loop (which may still improve it). It draws from its own
    generator, spawned from ``rng`` without advancing it. Returns the INFEASIBLE result when
    the rescue's proof holds, else None."""
    t0 = time.perf_counter()
    own = np.random.default_rng(rng.bit_generator.seed_seq.spawn(1)[0])  # type: ignore[attr-defined]
    bp = dataclasses.replace(params.build, noise=0.0)
    info["first_plan_s"] = None
    sets: dict[bool, frozenset[int]] = {}

    def direction(backward: bool) -> tuple[Instance, frozenset[int]]:
        if backward and not made:
            made.append(Instance(reversed_scene(scene)))
        d_inst = made[0] if backward else inst
        if backward not in sets:
            sets[backward] = _small_fvs_per_component(d_inst.graph, d_inst.reduced_fvs)
        return d_inst, sets[backward]

    directions = (False, True) if reverse else (False,)
    if scene.density >= DENSE:
        # Crowded: the cheap one-shot first (its own generator; the walks below are unchanged).
        shot = np.random.default_rng(rng.bit_generator.seed_seq.spawn(1)[0])  # type: ignore[attr-defined]
        # Exact shifts first where they are cheap, then the samples alone (.oneshot).
        tries = [(b, True) for b in directions if shifts_apply(inst)]
        for backward, shifts in tries + [(b, False) for b in directions]:
            d_inst, first_set = direction(backward)
            quick = one_shot(d_inst, first_set, shot, bp, shifts=shifts)
            if quick is not None:
                if best.offer(backwards(d_inst, quick) if backward else quick):
                    info["first_plan_s"] = time.perf_counter() - t0
                    info["first_one_shot"] = True
                break
    for backward in directions:
        d_inst, first_set = direction(backward)
        moves, _ = construct(d_inst, first_set, own, bp, deadline + params.first_grace)
        if moves is not None:
            if backward:
                moves = backwards(d_inst, moves)
            rejected = best.rejected
            kept = best.offer(moves)
            # Improved as before the one-shot when valid, even when the one-shot's was better.
            if kept or (best.moves is not None and best.rejected == rejected):
                if info["first_plan_s"] is None:
                    info["first_plan_s"] = time.perf_counter() - t0
                best.offer(improve(inst, moves, own, params, deadline))
                return None
    # Both walks stalled (a crowded scene). When the budget is too short for the loop's own
    # rescue: the loop's last resorts (the proof, the tight search, the candidate search), as
    # without the one-shot; past the deadline (by the grace) only when the one-shot found no
    # plan. A proof of infeasibility is returned; "infeasible over the candidates" is left to
    # the loop. Then the one-shot's plan is improved too.
    held = best.moves
    if deadline - time.perf_counter() < params.first_grace:
        end = deadline + (params.first_grace if held is None else 0.0)
        found = rescue(inst, own, end)
        if isinstance(found, Result):
            if held is None:
                return found  # proven infeasible
            # A validated plan is in hand, so this proof is wrong (a defect): said, not hidden.
            info["proof_contradicted"] = True
            found = None
        if found is None and len(inst.misplaced) <= params.search_objects:
            searched = _search(inst, own, params, end, [])
            found = searched if isinstance(searched, list) else None
        if found is not None:
            rejected = best.rejected
            if best.offer(found) or (held is not None and best.rejected == rejected):
                if info["first_plan_s"] is None:
                    info["first_plan_s"] = time.perf_counter() - t0
                best.offer(improve(inst, found, own, params, deadline))
    if held is not None:
        best.offer(improve(inst, held, own, params, deadline))
    return None


def _buffer_set(inst: Instance, seconds: float) -> tuple[FVS, frozenset[int], int]:
    """``(fvs, buffer set, loop bound)``: the minimum FVS of ``inst.graph`` within ``seconds``
    and the set and lower bound the loop uses. A search that returned before its time was up
    was never cut (every check in it compares the clock with its deadline), so its set and bound
    depend on the graph alone and are used; one that took its whole time may have been cut
    anywhere (on a loaded machine its set changed with the load, its size and "optimal" not),
    so the loop uses :func:`~rearrange.bounds.fvs.reduced_greedy_fvs` (as small as the cut
    program's sets on large scenes, often smaller) and the lower bound its search proves
    (bounded by a count of checks, :func:`~rearrange.bounds.fvs.fvs_lower_bound`) instead, which
    depend on the graph alone (docs/dependency.md, "Determinism")."""
    g = inst.graph
    comps = list(nx.strongly_connected_components(g))
    if any(len(c) > 1 for c in comps):
        # The integer program's import (about a second on a loaded machine) is not the
        # search's time: made before its clock starts (only when the search will need it).
        import scipy.optimize  # noqa: F401
    t0 = time.perf_counter()
    fvs = minimum_fvs(g, seconds)
    if time.perf_counter() - t0 < seconds:
        return fvs, fvs.nodes, fvs.lower_bound
    proven = 0
    for comp in comps:
        if len(comp) > 1 or any(g.has_edge(v, v) for v in comp):
            nodes = sorted(comp)
            pos = {v: i for i, v in enumerate(nodes)}
            out = [sum(1 << pos[w] for w in g.succ[v] if w in pos) for v in nodes]
            proven += fvs_lower_bound(out, (1 << len(nodes)) - 1, WALK_FVS_CHECKS)
    if not inst.reduced_fvs:
        inst.reduced_fvs.append(reduced_greedy_fvs(g))
    return fvs, inst.reduced_fvs[0], proven


def _small_fvs_per_component(g: nx.DiGraph, reduced: list[frozenset[int]] | None = None
                             ) -> frozenset[int]:
    """:func:`small_fvs` of each strongly connected component with a cycle: minimum for every
    small component, where one call on the whole graph would go greedy on a large scene. A
    component of more than :data:`FIRST_REDUCED_FROM` nodes (large scenes only) takes
    :func:`~rearrange.bounds.fvs.reduced_greedy_fvs` instead when that is smaller (on scenes of
    1000 objects often half the greedy's size: fewer buffer visits in the first plan); it is
    computed once for the whole graph and kept in ``reduced`` (``[set]``) for the loop."""
    comps = [c for c in nx.strongly_connected_components(g)
             if len(c) > 1 or any(g.has_edge(v, v) for v in c)]
    out: set[int] = set()
    for comp in comps:
        mine = small_fvs(g.subgraph(comp))
        if len(comp) > FIRST_REDUCED_FROM:
            if reduced is None:
                reduced = []
            if not reduced:
                reduced.append(reduced_greedy_fvs(g))
            other = reduced[0] & comp
            if len(other) < len(mine):
                mine = frozenset(other)
        out |= mine
    return frozenset(out)


def _remaining(stop: Stop) -> float:
    """Seconds left on ``stop``'s clock; criteria that wrap another one (a progress bar) are
    asked through their own ``remaining`` when they have one."""
    own = getattr(stop, "remaining", None)
    if callable(own):
        return float(own())
    return remaining(stop)


def _kind(iteration: int, directions: int, have: bool, extra: bool) -> str:
    """What iteration ``iteration`` of the loop does: the first constructions are plain walks
    in each direction; then, once there is a plan, a cycle of four: a walk with noise, a
    re-planned window (the best plan's moves up to a random cut, then a noisy walk from there;
    a beam construction instead while the best plan has more actions than the bound), an
    iterated-local-search kick, another re-planned window."""
    if iteration < directions or not have:
        return "walk"
    step = iteration % 4
    if step == 1:
        return "beam" if extra else "window"
    return ("walk", "window", "kick", "window")[step]


def _search(
    inst: Instance, rng: np.random.Generator, params: Params, deadline: float,
    reasons: list[str],
) -> list[Move] | Result | None:
    """The candidate search for a crowded scene (:mod:`.search`): moves, a NO_PLAN result
    marked ``infeasible_over_candidates`` when it ran out of arrangements, or None when the
    time ran out."""
    cands = candidates(inst, rng, params.search_candidates, params.search_grid)
    res = search(inst, cands, deadline)
    if res.moves is not None:
        return res.moves
    if res.exhausted:
        stuck = no_first_move(inst, rng, params.build.samples)
        why = infeasible_message(cands, res.expanded)
        return failed(f"{stuck}; {why}" if stuck else why, Status.NO_PLAN,
                      info={"infeasible_over_candidates": True})
    reasons.append(f"candidate search: time limit reached after {res.expanded} arrangements")
    return None


def no_first_move(inst: Instance, rng: np.random.Generator, samples: int) -> str | None:
    """"no first move: ..." when no goal is free and no sampled pose anywhere in the workspace
    fits any misplaced object (the start arrangement admits no action), else None."""
    walk = Walk(inst, (), BuildParams(), rng)
    if any(not walk.blockers[i] for i in inst.misplaced.tolist()):
        return None
    sc = inst.scene
    r = sc.rules
    for k in inst.misplaced.tolist():
        cand = sample_around(rng, inst.starts[k:k + 1, :2], float(inst.radius[k]),
                             inst.buffer_thetas(k), samples, (r.xmin, r.ymin, r.xmax, r.ymax),
                             uniform=16 * samples)
        cand = cand[inst.usable_buffer(k, cand)]
        others = np.flatnonzero(np.arange(sc.n) != k)
        if placeable(inst, k, cand, others, sc.starts[others], sc.start_footprints[others]).any():
            return None
    return "no first move: no goal is free and no buffer spot fits any object"


def _reason(stuck: str | None, reasons: list[str]) -> str:
    """Why nothing was found: the first-move reason when there is one, else the walks'."""
    if stuck is not None:
        return stuck
    seen = list(dict.fromkeys(reasons))
    if not seen:
        return "no plan found before the time limit"
    return "; ".join(seen[:3])
