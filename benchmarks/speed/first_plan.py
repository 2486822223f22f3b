"""Time to the first valid plan, and plans under a tiny time limit, run on demand:
``python benchmarks/speed/first_plan.py [--suite trlb:DIR | trlb] [--time-limit 0.1] [--max-n 40]
[--per-cell K] [--repeat R]``.

Per cell (density, n): how many instances ``rearrange.plan(..., time_limit=T)`` answers with a
valid plan, the median and largest time to the first plan of the anytime stream (``on_plan``:
seconds since the planner started, start-up and scene loading excluded; wall and the CPU time
of this process; with ``--repeat R`` the least of R runs, as the CPU time of one run on a shared
machine varies by a factor of up to two with the other jobs), and the first plan's actions over
the action bound. TRLB (Gao et al., ICRA
2022) reports n = 7..40 under 0.4 s at density 0.5 for its first (only) plan.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections import defaultdict

from rearrange import Plan, plan, validate
from rearrange.bounds import lower_bounds
from rearrange.experiments.suites import suite


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="trlb")
    ap.add_argument("--time-limit", type=float, default=0.1)
    ap.add_argument("--max-n", type=int, default=40)
    ap.add_argument("--max-density", type=float, default=0.5)
    ap.add_argument("--per-cell", type=int, default=10)
    ap.add_argument("--compare", type=float, default=10.0,
                    help="time limit of a second run on the instances without a plan at the limit")
    ap.add_argument("--repeat", type=int, default=1,
                    help="runs per instance; the times are the least over them")
    args = ap.parse_args()
    cells: dict[tuple[float, int], list] = defaultdict(list)
    for inst in suite(args.suite, runs=args.per_cell):
        d, n = inst.cell.get("density", 0.0), inst.cell["n"]
        if n <= args.max_n and d <= args.max_density + 1e-9 and len(cells[d, n]) < args.per_cell:
            cells[d, n].append(inst)
    if cells:
        # One call before the clock: the first plan() imports what the planner needs lazily,
        # which is start-up, not planning time.
        plan(next(iter(cells.values()))[0].scene(), "dependency", seed=0, time_limit=0.05)
    print(f"dependency planner, time limit {args.time_limit} s, suite {args.suite}")
    print(f"| density | n | plans at the limit | of the rest, plans at {args.compare:g} s "
          "| first plan: median ms (CPU) | max ms | first plan actions / bound |")
    print("|---|---|---|---|---|---|---|")
    for (d, n), insts in sorted(cells.items()):
        ok, later, wall, cpu, ratio = 0, 0, [], [], []
        for inst in insts:
            scene = inst.scene()
            runs: list[tuple[float, float, int]] = []  # (CPU s, wall s, actions) per run
            for r in range(max(1, args.repeat)):
                firsts: list[tuple[Plan, float]] = []
                c0 = time.process_time()

                def hear(p: Plan, c0: float = c0, firsts: list = firsts) -> None:
                    if not firsts:
                        firsts.append((p, time.process_time() - c0))

                res = plan(scene, "dependency", seed=0, time_limit=args.time_limit,
                           on_plan=hear)
                if r == 0:
                    if res.plan is not None and validate(res.plan).valid:
                        ok += 1
                    else:
                        again = plan(scene, "dependency", seed=0, time_limit=args.compare)
                        later += again.plan is not None and validate(again.plan).valid
                if firsts:
                    p, c = firsts[0]
                    runs.append((c, float(p.planning_time_s or 0.0), len(p.actions)))
            if runs:
                cpu.append(min(c for c, _, _ in runs))
                wall.append(min(w for _, w, _ in runs))
                ratio.append(runs[0][2] / max(1, lower_bounds(scene).action_bound))
        med = f"{1000 * statistics.median(wall):.0f} ({1000 * statistics.median(cpu):.0f})" \
            if wall else "-"
        mx = f"{1000 * max(wall):.0f}" if wall else "-"
        rt = f"{statistics.mean(ratio):.3f}" if ratio else "-"
        print(f"| {d:g} | {n} | {ok}/{len(insts)} | {later}/{len(insts) - ok} | {med} | {mx} "
              f"| {rt} |", flush=True)


if __name__ == "__main__":
    main()
