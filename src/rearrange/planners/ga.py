"""The paper's genetic algorithm (section 2.4), started from the constructive population (2.3).

A chromosome is the sequence of moved objects with one place pose per step; the operators M1'-M4
and the suffix crossover are plain functions taking an ``rng``; the fitness is the tool path after
repair, plus ``Phi12`` when the repaired plan still stops short. Where our operator conditions are
stricter than the paper's and why, the crossover misprint, the evolution and the gene caches:
docs/planners.md, "ga".
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rearrange.metrics import tool_path
from rearrange.params import check, param, part
from rearrange.placement import Footprints, conflicts
from rearrange.planners import constructive
from rearrange.planners.common import Move, failed, solved
from rearrange.planners.constructive import Params as ConstructiveParams
from rearrange.raster import DEFAULT_CELLS, G1, G2, Raster
from rearrange.result import Result, Status
from rearrange.scene import Scene
from rearrange.stop import Stop, remaining

NAME = "ga"

Step = tuple[float, float, float]
#: Chromosome evaluations kept before the cache is reset.
CACHE_SIZE = 200_000


@dataclass(frozen=True)
class Params:
    """Parameters of the genetic algorithm; defaults from the paper, sections 2.4 and 3.

    Parameters
    ----------
    iterations
        Generations (section 3: 300); the run is also bounded by the ``stop`` criterion.
    crossover, mutation
        ``P(c)`` and ``P(m)``. The paper sweeps them (Figs. 6-7) without a default; ours come
        from a sweep on the bundled example (docs/planners.md, "ga").
    h
        The per-iteration decay of ``P(m)``, in ``[0.9, 1]`` (section 2.4.1).
    elite
        Individuals that survive each iteration unchanged.
    tournament
        Individuals per parent tournament.
    constructive
        The constructive start (section 2.3, :class:`rearrange.planners.constructive.Params`);
        its ``population``, ``snap``, ``cells``, ``g1`` and ``g2`` are the GA's too: the
        population is the constructive's finished plans, cycled to ``population`` when some did
        not finish, and the fitness uses its raster.
    """

    iterations: int = param(300, ge=0)
    crossover: float = param(0.5, ge=0, le=1)
    mutation: float = param(0.7, ge=0, le=1)
    h: float = param(0.99, ge=0.9, le=1)
    elite: int = param(2, ge=0)
    tournament: int = param(2, ge=1)
    constructive: ConstructiveParams = part(ConstructiveParams)

    def __post_init__(self) -> None:
        check(self)
        if self.elite > self.constructive.population:
            raise ValueError("elite must be in [0, constructive.population]")


@dataclass(frozen=True)
class Chromosome:
    """A plan as moved objects (indices, the paper's ``p``) and one place pose per step."""

    objects: tuple[int, ...]
    places: tuple[Step, ...]

    def __post_init__(self) -> None:
        if len(self.objects) != len(self.places):
            raise ValueError("one place pose per step")

    def __len__(self) -> int:
        return len(self.objects)

    @classmethod
    def from_moves(cls, moves: Sequence[Move]) -> Chromosome:
        """From ``(object index, place pose)`` moves."""
        return cls(tuple(int(k) for k, _ in moves),
                   tuple((float(p[0]), float(p[1]), float(p[2])) for _, p in moves))

    def moves(self) -> list[Move]:
        """As ``(object index, place pose)`` moves."""
        return list(zip(self.objects, self.places, strict=True))

    def take(self, order: Sequence[int]) -> Chromosome:
        """The steps at positions ``order``, in that order (poses travel with their steps)."""
        return Chromosome(tuple(self.objects[i] for i in order),
                          tuple(self.places[i] for i in order))


Operator = Callable[[Chromosome, np.random.Generator], Chromosome]


def _pick(rng: np.random.Generator, options: Sequence[int]) -> int:
    return options[int(rng.integers(len(options)))]


def _first_valid(
    ch: Chromosome, rng: np.random.Generator, targets: Callable[[int], list[int]]
) -> tuple[int, int] | None:
    """A uniformly random start ``i`` that has valid partners, and a uniformly random partner."""
    for i in rng.permutation(len(ch)).tolist():
        options = targets(i)
        if options:
            return i, _pick(rng, options)
    return None


def _reinsert_targets(p: tuple[int, ...], i: int) -> list[int]:
    out = []
    for step in (1, -1):
        j = i + step
        while 0 <= j < len(p) and p[j] != p[i]:
            out.append(j)
            j += step
    return out


def _swap_targets(p: tuple[int, ...], i: int) -> list[int]:
    out = []
    between: set[int] = set()
    for j in range(i + 1, len(p)):
        if p[j] == p[i]:
            break
        if p[j] not in between:
            out.append(j)
        between.add(p[j])
    return out


def _invert_targets(p: tuple[int, ...], i: int) -> list[int]:
    out = []
    seen = {p[i]}
    for j in range(i + 1, len(p)):
        if p[j] in seen:
            break
        seen.add(p[j])
        out.append(j)
    return out


def m1_reinsert(ch: Chromosome, rng: np.random.Generator) -> Chromosome:
    """M1': move one step to another position, never past another step of the same object."""
    pick = _first_valid(ch, rng, functools.partial(_reinsert_targets, ch.objects))
    if pick is None:
        return ch
    i, j = pick
    order = [t for t in range(len(ch)) if t != i]
    order.insert(j, i)
    return ch.take(order)


def m2_swap(ch: Chromosome, rng: np.random.Generator) -> Chromosome:
    """M2': swap two steps of different objects, neither of which moves in between."""
    pick = _first_valid(ch, rng, functools.partial(_swap_targets, ch.objects))
    if pick is None:
        return ch
    i, j = pick
    order = list(range(len(ch)))
    order[i], order[j] = j, i
    return ch.take(order)


def m3_invert(ch: Chromosome, rng: np.random.Generator) -> Chromosome:
    """M3': reverse a segment of steps whose objects are all distinct."""
    pick = _first_valid(ch, rng, functools.partial(_invert_targets, ch.objects))
    if pick is None:
        return ch
    i, j = pick
    order = list(range(len(ch)))
    order[i:j + 1] = order[i:j + 1][::-1]
    return ch.take(order)


def m4_reposition(
    ch: Chromosome, rng: np.random.Generator, *, goals: NDArray[np.float64], sigma: float,
    snap: float,
) -> Chromosome:
    """M4: give one buffer step a new place pose, ``N(goal, sigma^2 I)`` with the goal heading."""
    buffers = [t for t, (k, p) in enumerate(zip(ch.objects, ch.places, strict=True))
               if p != tuple(goals[k].tolist())]
    if not buffers:
        return ch
    t = _pick(rng, buffers)
    new = constructive.propose(goals[ch.objects[t]], sigma, snap, rng)
    places = list(ch.places)
    places[t] = (float(new[0]), float(new[1]), float(new[2]))
    return Chromosome(ch.objects, tuple(places))


def m4_for(scene: Scene, snap: float = 1.0) -> Operator:
    """:func:`m4_reposition` bound to ``scene``'s goals and ``sigma = min_dim`` (section 2.4.1)."""
    return functools.partial(m4_reposition, goals=scene.goals, sigma=scene.min_dim, snap=snap)


def crossover_lengths(a: Chromosome, b: Chromosome) -> list[int]:
    """Suffix lengths ``L`` at which ``a`` and ``b`` may be crossed (section 2.4.2).

    The last ``L`` steps of both hold the same multiset of objects in a different order, and at
    least one parent keeps a prefix (else the children are the parents swapped).
    """
    pa, pb = a.objects, b.objects
    la, lb = len(pa), len(pb)
    balance: dict[int, int] = {}
    unbalanced = 0
    differs = False
    out = []
    for length in range(1, min(la, lb) + 1):
        x, y = pa[la - length], pb[lb - length]
        differs |= x != y
        for obj, d in ((x, 1), (y, -1)):
            before = balance.get(obj, 0)
            balance[obj] = before + d
            unbalanced += (before + d != 0) - (before != 0)
        if unbalanced == 0 and differs and not length == la == lb:
            out.append(length)
    return out


def crossover_at(a: Chromosome, b: Chromosome, length: int) -> tuple[Chromosome, Chromosome]:
    """Exchange the last ``length`` steps of ``a`` and ``b`` (poses travel with their steps)."""
    ca, cb = len(a) - length, len(b) - length
    return (Chromosome(a.objects[:ca] + b.objects[cb:], a.places[:ca] + b.places[cb:]),
            Chromosome(b.objects[:cb] + a.objects[ca:], b.places[:cb] + a.places[ca:]))


def crossover(
    a: Chromosome, b: Chromosome, rng: np.random.Generator
) -> tuple[Chromosome, Chromosome]:
    """One-point crossover at a uniformly random valid suffix length; the parents if none."""
    lengths = crossover_lengths(a, b)
    if not lengths:
        return a, b
    return crossover_at(a, b, _pick(rng, lengths))


@dataclass(frozen=True)
class Evaluation:
    """A repaired chromosome, its tool path, whether it reaches the goal, and its fitness."""

    chromosome: Chromosome
    path: float
    complete: bool
    fitness: float


class Evaluator:
    """Repairs and scores chromosomes of one scene, with caches (docs/planners.md, "ga")."""

    def __init__(self, scene: Scene, cells: int = DEFAULT_CELLS, g1: float = G1, g2: float = G2):
        self.scene = scene
        self.rules = scene.rules
        self._raster_args = (cells, g1, g2)
        self._raster: Raster | None = None
        self._gene: dict[tuple[int, Step], int] = {}
        self._obj: list[int] = []
        self._pose: list[Step] = []
        self._fp: list[Footprints | None] = []
        self._box: list[tuple[float, float, float, float]] = []
        self._ok: list[bool] = []
        self._pair: dict[tuple[int, int], bool] = {}
        self._term: dict[int, float] = {}
        self._cache: dict[Chromosome, Evaluation] = {}
        self.home = (scene.home.x, scene.home.y) if scene.home is not None else None
        self.start = [self.gene(k, tuple(scene.starts[k].tolist())) for k in range(scene.n)]
        self.goal = [self.gene(k, tuple(scene.goals[k].tolist())) for k in range(scene.n)]
        self.evaluations = 0

    @property
    def genes(self) -> int:
        """Distinct (object, pose) genes seen so far."""
        return len(self._obj)

    def gene(self, k: int, pose: tuple[float, ...]) -> int:
        """The id of object ``k`` at ``pose``; new genes get their box and static verdict."""
        key = (k, (pose[0], pose[1], pose[2]))
        g = self._gene.get(key)
        if g is not None:
            return g
        g = len(self._obj)
        self._gene[key] = g
        body = self.scene.bodies[k]
        box = body.box(pose[0], pose[1], pose[2])
        r = self.rules
        e = r.eps
        ok = not (box[0] < r.xmin - e or box[1] < r.ymin - e
                  or box[2] > r.xmax + e or box[3] > r.ymax + e)
        fp = None
        if ok:
            fp = body.prints(np.array([key[1]], dtype=float))
            if len(r.obstacles):
                obs = r.obstacles
                ok = not conflicts(fp.take(np.zeros(len(obs), dtype=np.intp)), obs,
                                   r.clearance).any()
        self._obj.append(k)
        self._pose.append(key[1])
        self._fp.append(fp)
        self._box.append(box)
        self._ok.append(ok)
        return g

    def _conflict(self, g: int, h: int) -> bool:
        key = (g, h) if g < h else (h, g)
        hit = self._pair.get(key)
        if hit is None:
            a, b = self._box[g], self._box[h]
            c = self.rules.clearance
            hit = False
            if b[0] < a[2] + c and b[2] > a[0] - c and b[1] < a[3] + c and b[3] > a[1] - c:
                fg, fh = self._fp[g], self._fp[h]
                assert fg is not None and fh is not None  # both inside the workspace
                hit = bool(conflicts(fg, fh, c)[0])
            self._pair[key] = hit
        return hit

    def _free(self, g: int, k: int, cur: list[int]) -> bool:
        if not self._ok[g]:
            return False
        return not any(self._conflict(g, h) for j, h in enumerate(cur) if j != k)

    def _phi12(self, cur: list[int]) -> float:
        if self._raster is None:
            cells, g1, g2 = self._raster_args
            self._raster = Raster(self.scene, cells=cells, g1=g1, g2=g2)
        total = self._raster.base
        for k, g in enumerate(cur):
            t = self._term.get(g)
            if t is None:
                t = self._term[g] = self._raster.term(k, self._pose[g])
            total += t
        return total

    def __call__(self, ch: Chromosome) -> Evaluation:
        """Repair and score ``ch`` (cached)."""
        hit = self._cache.get(ch)
        if hit is not None:
            return hit
        self.evaluations += 1
        cur = list(self.start)
        objs: list[int] = []
        places: list[Step] = []
        for k, p in zip(ch.objects, ch.places, strict=True):
            g = self.gene(k, p)
            if g != cur[k] and self._free(g, k, cur):
                cur[k] = g
                objs.append(k)
                places.append(p)
        self._complete(cur, objs, places)
        fixed = Chromosome(tuple(objs), tuple(places))
        picks = np.empty((len(objs), 2))
        last = {k: self._pose[self.start[k]][:2] for k in set(objs)}
        for t, k in enumerate(objs):
            picks[t] = last[k]
            last[k] = (places[t][0], places[t][1])
        loaded, empty = tool_path(picks, np.array(places).reshape(-1, 3), self.home)
        path = loaded + empty
        complete = cur == self.goal
        fitness = path if complete else path + self._phi12(cur)
        ev = Evaluation(fixed, path, complete, fitness)
        if len(self._cache) >= CACHE_SIZE:
            # A plain reset: 300 iterations of 30 children stay far below it (memory bound only).
            self._cache.clear()
        self._cache[ch] = ev
        if fixed != ch:
            self._cache.setdefault(fixed, ev)
        return ev

    def _complete(self, cur: list[int], objs: list[int], places: list[Step]) -> None:
        """Send objects to their free goals, nearest to the tool first, while any is free."""
        todo = [k for k in range(len(cur)) if cur[k] != self.goal[k]]
        while todo:
            tool = (places[-1][0], places[-1][1]) if places else self.home
            free = [k for k in todo if self._free(self.goal[k], k, cur)]
            if not free:
                return
            if tool is not None:
                tx, ty = tool
                k = min(free, key=lambda j: math.hypot(self._pose[cur[j]][0] - tx,
                                                       self._pose[cur[j]][1] - ty))
            else:
                k = free[0]
            cur[k] = self.goal[k]
            objs.append(k)
            places.append(self._pose[self.goal[k]])
            todo.remove(k)


def _tournament(pop: list[Evaluation], entrants: Sequence[int]) -> Evaluation:
    return min((pop[i] for i in entrants), key=lambda e: e.fitness)


def evolve(
    scene: Scene,
    start: Sequence[Sequence[Move]],
    stop: Stop,
    rng: np.random.Generator,
    params: Params,
    evaluator: Evaluator | None = None,
    deadline: float = math.inf,
) -> tuple[Evaluation, list[dict[str, float]], int, list[Evaluation]]:
    """Run the GA from the move lists ``start`` (at least one must reach the goal, else
    ``ValueError``), cycled to the population size; ``stop(best_cost)`` is called every iteration,
    and the run also ends at ``deadline`` (a :func:`time.perf_counter` value).

    Returns the best complete individual, per-iteration stats (entry 0 is the initial
    population), the iterations done and the final population.
    """
    cp = params.constructive
    ev = evaluator if evaluator is not None else Evaluator(scene, cp.cells, cp.g1, cp.g2)
    pop = [ev(Chromosome.from_moves(start[i % len(start)])) for i in range(cp.population)]
    complete = [e for e in pop if e.complete]
    if not complete:
        raise ValueError("no start plan reaches the goal")
    best = min(complete, key=lambda e: e.path)
    ops: list[Operator] = [m1_reinsert, m2_swap, m3_invert, m4_for(scene, cp.snap)]
    stats = [{"best": best.path, "mean": float(np.mean([e.fitness for e in pop]))}]
    p_m = params.mutation
    it = 0
    while it < params.iterations and not stop(best.path) and time.perf_counter() < deadline:
        it += 1
        ranked = sorted(pop, key=lambda e: e.fitness)
        nxt = ranked[:params.elite]
        # All tournament entrants of the iteration in one draw (one call is much cheaper).
        pairs = (cp.population - params.elite + 1) // 2
        draw = rng.integers(len(pop), size=(pairs, 2, params.tournament)).tolist()
        for entrants in draw:
            a = _tournament(pop, entrants[0]).chromosome
            b = _tournament(pop, entrants[1]).chromosome
            if rng.random() < params.crossover:
                a, b = crossover(a, b, rng)
            for child in (a, b):
                if rng.random() < p_m:
                    child = ops[int(rng.integers(len(ops)))](child, rng)
                e = ev(child)
                if e.complete and e.path < best.path:
                    best = e
                if len(nxt) < cp.population:
                    nxt.append(e)
        pop = nxt
        p_m *= params.h
        stats.append({"best": best.path, "mean": float(np.mean([e.fitness for e in pop]))})
    return best, stats, it, pop


def plan(scene: Scene, stop: Stop, rng: np.random.Generator, params: Params) -> Result:
    """The paper's planner: the constructive heuristic, then the GA on its population.

    The time left on ``stop`` bounds both phases together; the constructive phase checks only
    that time (so an iteration cap counts GA iterations) and the GA calls ``stop`` once per
    iteration. ``Result.info``:
    ``"constructive_costs"`` (tool paths of the starting plans), ``"constructive_best"``,
    ``"constructive_iterations"``, ``"evaluations"`` (chromosomes scored) and ``"genes"``.
    """
    # A time limit's clock starts at the first call of ``stop``, which the GA makes; so the
    # deadline is fixed here, to bound both phases together.
    deadline = time.perf_counter() + remaining(stop)
    run = constructive.construct(scene, rng, params.constructive,
                                 lambda best: time.perf_counter() >= deadline)
    if not run.moves:
        return failed(f"the constructive start reached the goal in no solution in "
                      f"{run.iterations} iterations", Status.NO_PLAN)
    cp = params.constructive
    ev = Evaluator(scene, cp.cells, cp.g1, cp.g2)
    best, stats, iterations, _ = evolve(scene, run.moves, stop, rng, params, ev, deadline)
    costs = [constructive.moves_path(scene, m) for m in run.moves]
    status = Status.OPTIMAL if not scene.misplaced.any() else Status.FEASIBLE
    result = solved(scene, best.chromosome.moves(), NAME, params, status=status,
                    iterations=iterations, stats=stats)
    result.info = {"constructive_costs": costs, "constructive_best": min(costs),
                   "constructive_iterations": run.iterations, "evaluations": ev.evaluations,
                   "genes": ev.genes}
    return result
