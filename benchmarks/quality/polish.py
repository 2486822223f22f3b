"""What the order post-optimisation gains, run on demand: ``python benchmarks/quality/polish.py``.

For TRLB disc pairs (``--trlb DIR``: the arrangements folder, ``D=0.x/n=N/k_N_0.x.json``) and
generated rectangles, plans each instance with ``dependency`` (``--time-limit`` seconds, seed 0),
then post-optimises the plan's order with :func:`rearrange.planners.dependency.polish.polish`
(OR-Tools, ``--solutions``), and prints one Markdown row per instance: actions, path / path
bound before and after, and the polish time. Every polished plan is validated.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def main() -> None:
    from rearrange import plan, validate
    from rearrange.bounds.path import path_bound
    from rearrange.experiments.suites import _trlb_pair
    from rearrange.generate import generate
    from rearrange.planners.common import build_plan
    from rearrange.planners.dependency.instance import Instance
    from rearrange.planners.dependency.polish import polish
    from rearrange.planners.dependency.schedule import path_length

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trlb", default="/work/trlb/disk_experiments/arrangements")
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--solutions", type=int, default=100)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    cases = []
    for d in ("0.3", "0.4"):
        for n in (20, 40):
            folder = Path(args.trlb) / f"D={d}" / f"n={n}"
            for k in range(args.runs):
                name = f"trlb D={d} n={n} #{k}"
                cases.append((name, _trlb_pair(str(folder / f"{k}_{n}_{d}.json"),
                                               str(folder / f"{k + 1}_{n}_{d}.json"), name)))
    for d2 in (0.2, 0.3):
        for k in range(args.runs):
            cases.append((f"rectangles D={d2} n=20 #{k}", generate(20, d2, "rectangle", k)))
    print(f"| instance | actions | path / bound | polished | polish s |  (--solutions "
          f"{args.solutions}, --time-limit {args.time_limit})")
    print("|---|---|---|---|---|")
    for name, scene in cases:
        res = plan(scene, planner="dependency", seed=0, time_limit=args.time_limit)
        if res.plan is None:
            print(f"| {name} | no plan | | | |")
            continue
        inst = Instance(scene)
        moves = [(scene.index[a.object], a.place.as_tuple()) for a in res.plan.actions]
        pb = path_bound(scene, actions=len(moves))
        assert pb is not None
        t = time.perf_counter()
        out = polish(inst, moves, time.perf_counter() + 60.0, args.solutions)
        dt = time.perf_counter() - t
        assert validate(build_plan(scene, out, "dependency")).valid
        print(f"| {name} | {len(moves)} | {path_length(inst, moves) / pb.value:.4f} "
              f"| {path_length(inst, out) / pb.value:.4f} | {dt:.2f} |")


if __name__ == "__main__":
    main()
