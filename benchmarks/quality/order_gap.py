"""Where the gap between a plan's path and its path bound lies, run on demand:
``python benchmarks/quality/order_gap.py [--trlb DIR] [--cells 0.3:100,0.4:20] [--runs 2]
[--seconds 30] [--milp 0]``.

For TRLB disc pairs (arrangement ``k`` to ``k + 1``), plans each instance with ``dependency``
(``--time-limit`` seconds, seed 0) and keeps the plan's moves (which object goes where, every
pose fixed). Then, for those moves: the shortest order OR-Tools' guided local search finds in
``--seconds`` under the plan's order constraints (every order that respects them is valid:
:mod:`rearrange.planners.dependency.polish`), and the shortest it finds in any order (no
constraints: what the same moves would cost if no object were ever in another's way). Also
``path_bound`` (as ``rearrange plan`` prints it) and, with ``--milp S``, the sequence bound's
relaxed event problem (docs/bounds.md) solved as an integer program with the same cuts added
lazily, ``S`` seconds per broken set, up to 40 misplaced objects (its dual bound when cut
short; an experiment, not a bound the library uses). Prints one Markdown row per instance;
every reordered plan is validated.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np


def _milp_bound(ev: object, alts: list, seconds: float) -> tuple[float, bool]:
    """The least ``max_i (c_i x - cut_i)`` over integer successions of ``ev`` with subtour and
    precedence cuts added until none is violated (True) or the time is up (False, the solver's
    dual bound so far)."""
    from scipy.optimize import Bounds, LinearConstraint, milp
    from scipy.sparse import csr_array, vstack

    from rearrange.bounds.sequence_lp import new_cuts

    n = ev.size  # type: ignore[attr-defined]
    dy, dx = np.nonzero(~ev.forbid)  # type: ignore[attr-defined]
    nv = len(dy) + 1
    obj = np.zeros(nv)
    obj[-1] = 1.0
    cols = np.arange(len(dy))
    a_eq = csr_array((np.ones(2 * len(dy)), (np.concatenate([dy, n + dx]), np.tile(cols, 2))),
                     shape=(2 * n, nv))
    rows = [csr_array(np.append(c[dy, dx], -1.0)[None, :]) for c, _ in alts]
    lo = [-np.inf] * len(alts)
    hi = [cut for _, cut in alts]
    integ = np.ones(nv)
    integ[-1] = 0
    lb, ub = np.zeros(nv), np.ones(nv)
    lb[-1], ub[-1] = -max(hi), np.inf
    end = time.perf_counter() + seconds
    best, seen, budget = -math.inf, set(), [10**9]
    while (left := end - time.perf_counter()) > 0:
        cons = LinearConstraint(vstack([a_eq, *rows]).tocsr(), np.concatenate([np.ones(2 * n), lo]),
                                np.concatenate([np.ones(2 * n), hi]))
        res = milp(obj, constraints=cons, bounds=Bounds(lb, ub), integrality=integ,
                   options={"time_limit": left})
        if res.x is None:
            break
        best = max(best, float(getattr(res, "mip_dual_bound", res.fun)))
        if res.status != 0:
            break
        cuts = new_cuts(np.round(res.x[:-1]), dy, dx, n, ev.prec, budget, seen)  # type: ignore[attr-defined]
        for sel, vals, bound in cuts:
            v = np.zeros(nv)
            v[sel] = vals
            rows.append(csr_array(v[None, :]))
            lo.append(-np.inf)
            hi.append(bound)
        if not cuts:
            return best, True
    return best, False


def _events_milp(scene: object, actions: int, seconds: float) -> tuple[float, bool] | None:
    """The least integer-program value over the minimum broken sets, raised to the loaded
    travel (None when the sets are not known)."""
    import networkx as nx

    from rearrange.bounds import path as bp
    from rearrange.bounds import sequence_lp as sl

    g = bp.robust_graph(scene)
    idx = np.flatnonzero(scene.misplaced)  # type: ignore[attr-defined]
    m = len(idx)
    local = {int(v): t for t, v in enumerate(idx.tolist())}
    sub = nx.relabel_nodes(g.subgraph(local), local)
    sets = sl.broken_sets(sub, min(actions - m, m))
    if sets is None or scene.home is not None:  # type: ignore[attr-defined]
        return None
    starts, goals = scene.starts[idx, :2], scene.goals[idx, :2]  # type: ignore[attr-defined]
    sep = bp.separations(scene)[np.ix_(idx, idx)]
    preds = [sorted(sub.predecessors(i)) for i in range(m)]
    values, exact = [], True
    for broken in sorted(sets, key=sorted):
        pair = [sl.Events(starts, goals, sep, preds, sorted(broken), None, carry)
                for carry in (False, True)]
        between = pair[0].size - 2
        alts = [(ev.cost, 2 * bp.POINT_SLACK * (ev.inside + between)) for ev in pair]
        value, done = _milp_bound(pair[0], alts if broken else alts[:1], seconds)
        values.append(value)
        exact &= done
    return max(min(values), bp._loaded(scene, idx)), exact


def main() -> None:
    from rearrange import plan, validate
    from rearrange.bounds.path import path_bound
    from rearrange.experiments.suites import _trlb_pair
    from rearrange.planners import tour
    from rearrange.planners.common import build_plan
    from rearrange.planners.dependency.instance import Instance
    from rearrange.planners.dependency.polish import _route
    from rearrange.planners.dependency.schedule import constraints, path_length, timeline

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trlb", default="/work/trlb/disk_experiments/arrangements")
    ap.add_argument("--cells", default="0.3:100,0.4:20,0.4:40,0.4:100,0.5:20,0.5:40",
                    help="density:n pairs")
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--seconds", type=float, default=30.0, help="guided local search per order")
    ap.add_argument("--milp", type=float, default=0.0, help="integer program per broken set")
    args = ap.parse_args()
    print(f"dependency {args.time_limit:g} s, seed 0; guided local search {args.seconds:g} s"
          + (f"; integer program {args.milp:g} s per broken set" if args.milp else ""))
    print("| instance | actions | path / bound | best order found / bound | any order / bound "
          "| integer program / bound |")
    print("|---|---|---|---|---|---|")
    for cell in args.cells.split(","):
        d, n = cell.split(":")
        folder = Path(args.trlb) / f"D={d}" / f"n={n}"
        for k in range(args.runs):
            name = f"D={d} n={n} #{k}"
            scene = _trlb_pair(str(folder / f"{k}_{n}_{d}.json"),
                               str(folder / f"{k + 1}_{n}_{d}.json"), name)
            res = plan(scene, planner="dependency", seed=0, time_limit=args.time_limit)
            if res.plan is None:
                print(f"| {name} | no plan | | | | |")
                continue
            inst = Instance(scene)
            moves = [(scene.index[a.object], a.place.as_tuple()) for a in res.plan.actions]
            pb = path_bound(scene, actions=len(moves))
            assert pb is not None
            tl = timeline(inst, moves)
            cons = constraints(inst, moves)
            assert cons is not None
            ratios = []
            for before in (cons, ()):
                prob = tour.Problem.from_points(tl.pick, tl.place, inst.home, inst.home, before)
                order = _route(prob, time.perf_counter() + args.seconds, 10**9)
                assert order is not None and prob.feasible(order)
                if before:
                    out = [moves[t] for t in order]
                    assert validate(build_plan(scene, out, "dependency")).valid
                ratios.append(prob.cost_of(order) + float(
                    np.hypot(*(tl.place[:, :2] - tl.pick[:, :2]).T).sum()))
            milp = ""
            if args.milp and int(scene.misplaced.sum()) <= 40:
                found = _events_milp(scene, len(moves), args.milp)
                if found is not None:
                    milp = f"{found[0] / pb.value:.4f}" + ("" if found[1] else " (cut short)")
            print(f"| {name} | {len(moves)} | {path_length(inst, moves) / pb.value:.4f} "
                  f"| {ratios[0] / pb.value:.4f} | {ratios[1] / pb.value:.4f} | {milp} |",
                  flush=True)


if __name__ == "__main__":
    main()
