"""Proofs of infeasibility (rearrange.bounds.reach) against exhaustive search on grids."""

from __future__ import annotations

import copy
import itertools
from collections import deque
from typing import Any

import numpy as np
import pytest
import shapely

from rearrange import Scene, validate
from rearrange.bounds.reach import (
    CERT_FORMAT,
    certificate,
    check_certificate,
    prove_infeasible,
    reach,
)
from rearrange.planners.common import build_plan


def discs(width: float, height: float, starts: list[tuple[float, float]],
          goals: list[tuple[float, float]], r: float = 1.0, **extra: Any) -> Scene:
    objs = [{"id": k + 1, "shape": {"type": "circle", "radius": r},
             "start": {"x": s[0], "y": s[1]}, "goal": {"x": g[0], "y": g[1]}}
            for k, (s, g) in enumerate(zip(starts, goals, strict=True))]
    return Scene.from_dict({"workspace": {"xmin": 0, "ymin": 0, "xmax": width, "ymax": height},
                            "objects": objs, **extra})


def grid_search(scene: Scene, points: list[tuple[float, float]]
                ) -> tuple[list[tuple[int, tuple[float, float, float]]] | None,
                           list[set[tuple[float, float]]]]:
    """Breadth-first search over every arrangement of the discs on ``points`` (plus starts
    and goals): a plan when one exists on the grid, and every position each disc reaches."""
    n = scene.n
    r = [o.shape.radius for o in scene.objects]  # type: ignore[union-attr]
    ws = scene.workspace
    own = [[(o.start.x, o.start.y), (o.goal.x, o.goal.y)] for o in scene.objects]
    spots = [sorted({p for p in [*points, *own[k]]
                     if ws.xmin + r[k] <= p[0] <= ws.xmax - r[k]
                     and ws.ymin + r[k] <= p[1] <= ws.ymax - r[k]}) for k in range(n)]
    start = tuple(own[k][0] for k in range(n))
    goal = tuple(own[k][1] for k in range(n))
    parent: dict[tuple[tuple[float, float], ...], Any] = {start: None}
    seen: list[set[tuple[float, float]]] = [{start[k]} for k in range(n)]
    queue = deque([start])
    found = None
    while queue:
        state = queue.popleft()
        if state == goal:
            found = state
            break
        for k in range(n):
            for p in spots[k]:
                if p == state[k]:
                    continue
                # Discs conflict when closer than the sum of radii (a margin for the 1e-6 area
                # tolerance does not matter on these grids).
                if any(j != k and np.hypot(p[0] - state[j][0], p[1] - state[j][1])
                       < r[k] + r[j] - 1e-9 for j in range(n)):
                    continue
                child = (*state[:k], p, *state[k + 1:])
                if child not in parent:
                    parent[child] = (state, k, p)
                    seen[k].add(p)
                    queue.append(child)
    if found is None:
        return None, seen
    moves = []
    link = parent[found]
    while link is not None:
        prev, k, p = link
        moves.append((k, (p[0], p[1], 0.0)))
        link = parent[prev]
    return moves[::-1], seen


def test_two_discs_that_cannot_pass_are_proven_infeasible() -> None:
    sc = discs(4.0, 2.0, [(1, 1), (3, 1)], [(3, 1), (1, 1)])
    proof = prove_infeasible(sc)
    assert proof is not None
    assert "reachable regions" in proof.message
    cert = certificate(sc, proof.reach)
    assert cert["format"] == CERT_FORMAT
    ok = check_certificate(sc, cert)
    assert ok.closed and ok.infeasible, ok.reason


def test_room_to_pass_is_not_proven_infeasible() -> None:
    # The same swap in a workspace with room for a third disc: solvable.
    sc = discs(6.0, 2.0, [(1, 1), (3, 1)], [(3, 1), (1, 1)])
    assert prove_infeasible(sc) is None
    res = reach(sc, stop_when_reachable=False)
    assert res is not None and res.closed and not res.unreachable
    assert check_certificate(sc, certificate(sc, res)).closed


def test_a_tampered_certificate_is_rejected() -> None:
    sc = discs(4.0, 2.0, [(1, 1), (3, 1)], [(3, 1), (1, 1)])
    proof = prove_infeasible(sc)
    assert proof is not None
    cert = certificate(sc, proof.reach)
    # Shrinking a region to nothing leaves the start pocket outside it: not closed.
    shrunk = copy.deepcopy(cert)
    shrunk["regions"][0]["polygons"] = []
    shrunk["margin"] = 0.0
    assert not check_certificate(sc, shrunk).closed
    # The same regions on a roomier scene are not closed there.
    roomy = discs(6.0, 2.0, [(1, 1), (3, 1)], [(3, 1), (1, 1)])
    assert not check_certificate(roomy, cert).infeasible
    # Claiming an object whose goal is its start.
    wrong = copy.deepcopy(cert)
    wrong["unreachable"] = ["nobody"]
    assert not check_certificate(sc, wrong).infeasible
    assert not check_certificate(sc, {"format": "other"}).closed


def test_an_obstacle_takes_the_only_spare_room() -> None:
    # Two discs swap in a corridor; the room beside them would let one step aside (a plan
    # exists), but an obstacle fills it. Lifting passes over the obstacle; placing cannot.
    free = discs(7.0, 2.0, [(1, 1), (3, 1)], [(3, 1), (1, 1)])
    assert prove_infeasible(free) is None
    sc = discs(7.0, 2.0, [(1, 1), (3, 1)], [(3, 1), (1, 1)], obstacles=[
        {"shape": {"type": "rectangle", "width": 1, "height": 2}, "pose": {"x": 5, "y": 1}}])
    proof = prove_infeasible(sc)
    assert proof is not None
    assert check_certificate(sc, certificate(sc, proof.reach)).infeasible


def _corridor(rng: np.random.Generator) -> tuple[Scene, list[tuple[float, float]]]:
    """Discs of radius 1 in a corridor of height 2 on a grid of quarter radii."""
    n = int(rng.integers(2, 4))
    length = 2 * n + float(rng.integers(0, 9)) * 0.25
    xs = [1 + 0.25 * k for k in range(round((length - 2) / 0.25) + 1)]

    def arrangement() -> list[tuple[float, float]]:
        while True:
            pick = sorted(rng.choice(len(xs), size=n, replace=False).tolist())
            pos = [xs[i] for i in pick]
            if all(b - a >= 2 - 1e-9 for a, b in itertools.pairwise(pos)):
                order = rng.permutation(n).tolist()
                return [(pos[i], 1.0) for i in order]

    return discs(length, 2.0, arrangement(), arrangement()), [(x, 1.0) for x in xs]


def _square(rng: np.random.Generator) -> tuple[Scene, list[tuple[float, float]]]:
    """Two or three discs of radius 1 in a small box, on a grid of half radii."""
    n = int(rng.integers(2, 4))
    w = float(rng.choice([4.0, 4.5, 5.0]))
    h = float(rng.choice([2.0, 3.0, 4.0]))
    pts = [(1 + 0.5 * a, 1 + 0.5 * b) for a in range(int((w - 2) / 0.5) + 1)
           for b in range(int((h - 2) / 0.5) + 1)]

    def arrangement() -> list[tuple[float, float]]:
        for _ in range(1000):
            pick = [pts[i] for i in rng.choice(len(pts), size=n, replace=False).tolist()]
            if all(np.hypot(a[0] - b[0], a[1] - b[1]) >= 2 - 1e-9
                   for a, b in itertools.combinations(pick, 2)):
                return pick
        raise RuntimeError("no arrangement")

    while True:
        try:
            return discs(w, h, arrangement(), arrangement()), pts
        except RuntimeError:
            n = 2


@pytest.mark.parametrize(("family", "cases"), [(_corridor, 12), (_square, 8)])
def test_never_infeasible_when_a_grid_plan_exists(family: Any, cases: int) -> None:
    """Soundness: whenever exhaustive search finds a plan on the grid (a real plan), the proof
    does not claim infeasibility, and every position the grid plans reach lies in the closed
    regions. Some instances are proven infeasible, so the check is not vacuous."""
    rng = np.random.default_rng(12)
    proven = solvable = 0
    for _ in range(cases):
        sc, pts = family(rng)
        moves, seen = grid_search(sc, pts)
        proof = prove_infeasible(sc)
        if moves is not None:
            solvable += 1
            assert proof is None, (sc.model_dump(), proof)
            v = validate(build_plan(sc, moves, "grid"))
            assert v.valid, v.reason
        else:
            proven += proof is not None
        res = reach(sc, stop_when_reachable=False)
        assert res is not None and res.closed
        for k in range(sc.n):
            start = shapely.Point(sc.objects[k].start.x, sc.objects[k].start.y)
            region = shapely.union(res.regions[k], start)
            for p in seen[k]:
                assert shapely.distance(region, shapely.Point(p)) <= res.margin + 1e-9, (k, p)
    assert solvable > 0 and proven > 0, (solvable, proven)


def test_a_round_obstacle_counts_only_where_it_truly_is() -> None:
    # A disc obstacle leaves exactly the room for a disc beside it (touching): the swap below is
    # solvable, so the circumscribed polygon of the obstacle must not be used as if it were it.
    obstacle = {"shape": {"type": "circle", "radius": 1}, "pose": {"x": 7, "y": 1}}
    sc = discs(8.0, 2.0, [(1, 1), (3, 1)], [(3, 1), (1, 1)], obstacles=[obstacle])
    moves, _ = grid_search(sc, [(1 + 0.5 * k, 1.0) for k in range(9)])
    assert moves is not None
    v = validate(build_plan(sc, moves, "grid"))
    assert v.valid, v.reason
    assert prove_infeasible(sc) is None


def test_reach_distances_are_the_per_pair_bisection() -> None:
    """The vectorised distances equal a plain bisection per pair, and mean what they say: discs
    that much apart overlap by more than the threshold, a hair further they do not."""
    import math

    from rearrange.bounds.reach import reach_distances
    from rearrange.placement import OVERLAP_TOL, lens_area

    rng = np.random.default_rng(7)
    rho = rng.uniform(0.5, 30.0, 9)
    rho[3] = rho[4]
    area = math.pi * rho ** 2 * rng.uniform(1.0, 2.5, 9)
    got = reach_distances(rho, area, 0.0)
    for i, j in itertools.permutations(range(9), 2):
        a, b = np.array([rho[i]]), np.array([rho[j]])
        thr = OVERLAP_TOL * min(area[i], area[j])
        lo, hi = 0.0, float(a[0] + b[0])
        for _ in range(64):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if lens_area(np.array([mid]), a, b)[0] > thr else (lo, mid)
        assert got[i, j] == lo * (1 - 1e-12)
        assert lens_area(np.array([got[i, j]]), a, b)[0] > thr
        assert lens_area(np.array([hi * (1 + 1e-9)]), a, b)[0] <= thr
    assert np.all(np.diag(got) == 0)


def test_a_passed_deadline_claims_nothing() -> None:
    sc = discs(4.0, 2.0, [(1, 1), (3, 1)], [(3, 1), (1, 1)])
    res = reach(sc, deadline=0.0)
    assert res is not None and not res.closed and not res.infeasible
    assert prove_infeasible(sc, deadline=0.0) is None


def test_reach_distances_in_blocks_are_the_same(monkeypatch: pytest.MonkeyPatch) -> None:
    import math

    import rearrange.bounds.reach as reach_mod

    rng = np.random.default_rng(8)
    rho = rng.uniform(0.5, 30.0, 13)
    area = math.pi * rho ** 2 * rng.uniform(1.0, 2.5, 13)
    whole = reach_mod.reach_distances(rho, area, 0.0)
    monkeypatch.setattr(reach_mod, "BLOCK_PAIRS", 20)  # one row per block
    assert np.array_equal(reach_mod.reach_distances(rho, area, 0.0), whole)
    monkeypatch.setattr(reach_mod, "BLOCK_PAIRS", 40)  # three rows per block, a short last one
    assert np.array_equal(reach_mod.reach_distances(rho, area, 0.0), whole)
    assert np.array_equal(reach_mod.reach_distances(rho, area, 0.5),
                          (rho[:, None] + rho[None, :] + 0.5 - 2 * reach_mod.CLEARANCE_EPS)
                          * (1 - 1e-12) * ~np.eye(13, dtype=bool))
