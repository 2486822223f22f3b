"""The paper's constructive heuristic (section 2.3): 30 solutions grown by mutation only.

Each iteration proposes one pose (:func:`propose`) for a misplaced object of every unfinished
solution and keeps the move when the placement is allowed and ``Phi12`` does not increase; every
``clone_every`` iterations a solution of the worst quarter is replaced by a clone from the best.
Acceptance, cloning, what ``Result.info`` and ``Result.stats`` hold: docs/planners.md,
"constructive".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rearrange.geometry import Layout
from rearrange.metrics import tool_path
from rearrange.params import check, param
from rearrange.planners.common import Move, failed, solved
from rearrange.raster import DEFAULT_CELLS, G1, G2, Raster
from rearrange.result import Result, Status
from rearrange.scene import Scene
from rearrange.stop import Stop

NAME = "constructive"


@dataclass(frozen=True)
class Params:
    """Parameters of the constructive heuristic; defaults from the paper, section 2.3.

    Parameters
    ----------
    population, clone_every, quarter
        The paper's 30 solutions, cloning every 3 iterations, from and into quarters (25 %).
    snap
        Ours: a proposal whose sampled position falls within ``snap * sigma`` of the goal becomes
        the goal pose itself (see :func:`propose`); why 1.0: docs/planners.md, "constructive".
    max_iterations
        Caps the run; unfinished solutions are dropped.
    cells, g1, g2
        The raster's resolution and Eq. 3's weights.
    """

    population: int = param(30, ge=1)
    clone_every: int = param(3, ge=1)
    quarter: float = param(0.25, gt=0, le=0.5)
    snap: float = param(1.0, ge=0)
    max_iterations: int = param(5000, ge=0)
    cells: int = param(DEFAULT_CELLS, ge=1)
    g1: float = param(G1, kind=float, ge=0)
    g2: float = param(G2, kind=float, ge=0)

    def __post_init__(self) -> None:
        check(self)


def propose(
    goal: NDArray[np.float64], sigma: float, snap: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    """A new pose for an object whose goal is ``goal`` (section 2.3's mutation).

    The position is drawn from ``N(goal, sigma^2 I)`` (the paper's ``sigma = min_dim``). When it
    lands within ``snap * sigma`` of the goal, the goal pose itself is proposed (an exact copy),
    which happens with probability ``1 - exp(-snap^2 / 2)``: every other pose has probability 0,
    so the goal pose is the most likely outcome, as the paper requires. Otherwise the pose is a
    buffer placement with the object's *goal heading*, as in every buffer step of Table 4.
    """
    xy = goal[:2] + sigma * rng.standard_normal(2)
    if math.hypot(xy[0] - goal[0], xy[1] - goal[1]) <= snap * sigma:
        return goal.copy()
    return np.array([xy[0], xy[1], goal[2]])


@dataclass
class _Solution:
    """One growing plan: its state on the plane and in the raster, and its moves so far."""

    layout: Layout
    raster: Raster
    at_goal: NDArray[np.bool_]
    moves: list[Move] = field(default_factory=list)

    @property
    def finished(self) -> bool:
        return bool(self.at_goal.all())

    def clone(self) -> _Solution:
        return _Solution(self.layout.copy(), self.raster.copy(), self.at_goal.copy(),
                         list(self.moves))


def moves_path(scene: Scene, moves: list[Move]) -> float:
    """Tool path of a move list executed from the start poses (the scene's home counts)."""
    if not moves:
        return 0.0
    cur = scene.starts[:, :2].copy()
    picks = np.empty((len(moves), 2))
    places = np.empty((len(moves), 2))
    for t, (k, place) in enumerate(moves):
        picks[t] = cur[k]
        places[t] = place[0], place[1]
        cur[k] = places[t]
    home = (scene.home.x, scene.home.y) if scene.home is not None else None
    loaded, empty = tool_path(picks, places, home)
    return loaded + empty


@dataclass
class Construction:
    """What :func:`construct` grew: finished move lists (solution order) and per-iteration stats."""

    moves: list[list[Move]]
    stats: list[dict[str, float]]
    iterations: int


def construct(
    scene: Scene,
    rng: np.random.Generator,
    params: Params,
    should_stop: Callable[[float], bool],
) -> Construction:
    """Run the constructive heuristic; ``should_stop(best_cost)`` is asked once per iteration.

    ``best_cost`` is the shortest tool path among finished solutions (infinity before the first).
    """
    goals = scene.goals
    sigma = scene.min_dim
    base_layout = scene.layout()
    base_raster = Raster(scene, cells=params.cells, g1=params.g1, g2=params.g2)
    pop = [_Solution(base_layout.copy(), base_raster.copy(), ~scene.misplaced)
           for _ in range(params.population)]
    q = max(1, round(params.quarter * params.population))
    stats = [_row(pop)]
    best = math.inf
    it = 0
    while not all(s.finished for s in pop):
        if it >= params.max_iterations:
            break
        if should_stop(best):
            break
        it += 1
        for s in pop:
            if s.finished:
                continue
            todo = np.flatnonzero(~s.at_goal)
            k = int(todo[rng.integers(len(todo))])
            pose = propose(goals[k], sigma, params.snap, rng)
            if s.layout.first_conflict(k, pose) is not None:
                continue
            cells = s.raster.cells(k, pose)
            if s.raster.delta(k, pose, cells) > 1e-9:
                continue
            s.layout.move(k, pose)
            s.raster.move(k, pose, cells)
            s.moves.append((k, tuple(pose.tolist())))
            s.at_goal[k] = bool(np.array_equal(pose, goals[k]))
            if s.finished:
                best = min(best, moves_path(scene, s.moves))
        if it % params.clone_every == 0:
            _clone_step(scene, pop, q, rng)
        stats.append(_row(pop))
    done = [list(s.moves) for s in pop if s.finished]
    return Construction(done, stats, it)


def _row(pop: list[_Solution]) -> dict[str, float]:
    """One line of Fig. 4: best, mean and per-solution ``Phi12`` (exactly 0 once finished)."""
    phis = [0.0 if s.finished else s.raster.phi12 for s in pop]
    row = {"best": float(min(phis)), "mean": float(np.mean(phis))}
    row.update({f"phi_{i}": float(p) for i, p in enumerate(phis)})
    return row


def _clone_step(scene: Scene, pop: list[_Solution], q: int, rng: np.random.Generator) -> None:
    """Replace one of the worst ``q`` solutions by a clone of one of the best ``q``."""
    keys = [(0.0 if s.finished else s.raster.phi12, moves_path(scene, s.moves)) for s in pop]
    order = sorted(range(len(pop)), key=lambda i: keys[i])
    src = order[int(rng.integers(q))]
    dst = order[len(pop) - q + int(rng.integers(q))]
    # Equal solutions gain nothing from a copy; this also leaves a finished population alone.
    if keys[dst] > keys[src]:
        pop[dst] = pop[src].clone()


def plan(scene: Scene, stop: Stop, rng: np.random.Generator, params: Params) -> Result:
    """The constructive heuristic as a planner: the shortest finished plan of the population.

    ``Result.info``: ``"population"`` (the finished plans, a list of :class:`~rearrange.Plan`),
    ``"population_costs"`` (their tool paths) and ``"finished"`` (how many finished).
    """
    run = construct(scene, rng, params, stop)
    if not run.moves:
        return failed(f"no solution reached the goal in {run.iterations} iterations",
                      Status.NO_PLAN, iterations=run.iterations, stats=run.stats)
    costs = [moves_path(scene, m) for m in run.moves]
    best = int(np.argmin(costs))
    status = Status.OPTIMAL if not scene.misplaced.any() else Status.FEASIBLE
    result = solved(scene, run.moves[best], NAME, params, status=status,
                    iterations=run.iterations, stats=run.stats)
    population = [solved(scene, m, NAME, params).plan for m in run.moves]
    result.info = {"population": population, "population_costs": costs,
                   "finished": len(run.moves)}
    return result
