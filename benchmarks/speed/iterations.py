"""Speed of the dependency planner's anytime loop, run on demand:
``python benchmarks/speed/iterations.py [--iterations N] [--seeds S]``.

A fixed number of iterations (``time_limit=None, iterations=N``) on generated TRLB-style disc
scenes (the ``trlb`` suite's generator), so every version of the code does the same work and
returns the same plan: the time per iteration is then a fair speed comparison between commits
(``PYTHONPATH=<other checkout>/src python benchmarks/speed/iterations.py``). Prints per cell the
median wall and CPU time per iteration and the plans' mean path, which must agree between
versions that claim "same plans".
"""

from __future__ import annotations

import argparse
import statistics
import time

from rearrange import plan, validate
from rearrange.experiments.suites import suite

CELLS = ((0.5, 20), (0.4, 40), (0.4, 100))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    insts = {(i.cell["density"], i.cell["n"], i.name): i for i in suite("trlb", runs=args.seeds)}
    print(f"dependency planner, {args.iterations} iterations, seeds 0-{args.seeds - 1}")
    print("| cell | wall ms / iteration | CPU ms / iteration | mean path |")
    print("|---|---|---|---|")
    for d, n in CELLS:
        wall, cpu, paths = [], [], []
        for (dd, nn, _), inst in sorted(insts.items()):
            if (dd, nn) != (d, n):
                continue
            scene = inst.scene()
            t0, c0 = time.perf_counter(), time.process_time()
            res = plan(scene, "dependency", seed=0, time_limit=None, iterations=args.iterations)
            wall.append((time.perf_counter() - t0) / max(res.iterations, 1))
            cpu.append((time.process_time() - c0) / max(res.iterations, 1))
            assert res.plan is not None and validate(res.plan).valid, res.message
            paths.append(res.cost)
        print(f"| D={d} n={n} | {1e3 * statistics.median(wall):.1f} "
              f"| {1e3 * statistics.median(cpu):.1f} | {statistics.fmean(paths):.2f} |")


if __name__ == "__main__":
    main()
