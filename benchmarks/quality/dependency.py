"""Quality and speed of the ``dependency`` planner, run on demand (never timed in tests).

    python benchmarks/quality/dependency.py [--runs R] [--time-limit S] [--cells D:N,...]
                                          [--paper] [--compare greedy,clear-then-place]

Prints one table row per TRLB-like cell (discs, ``r = sqrt(D*W*H / (pi*n))`` in 1000 x 1000,
start and goal independent: the ``trlb`` suite of :mod:`rearrange.experiments.suites`):
instances solved, mean and max of ``actions / action_bound``, mean ``path / direct_path`` (the
path without home: these scenes have none), and the mean and max planning time. The TRLB column
repeats the path ratios TRLB reports (Gao et al., ICRA 2022) and the target (0.75 of them).
``--paper`` adds the seven-object paper-like scenes (the bundled example's objects at random
poses) with the greedy planner's path for comparison (target: at least 30 % shorter on
average). ``--compare`` runs other planners on the same instances. Every plan is checked with
:func:`rearrange.validate`; an invalid plan aborts the benchmark.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import dataclass, field

from rearrange import plan, validate
from rearrange.bounds import lower_bounds
from rearrange.experiments import suites
from rearrange.metrics import plan_metrics
from rearrange.scene import Scene

#: Path ratios (path / direct path) TRLB reports per (density, n); the target is 0.75 of them.
TRLB_PATH = {(0.3, 40): 2.08, (0.4, 10): 2.27, (0.4, 20): 2.30, (0.4, 40): 2.34,
             (0.5, 7): 2.61, (0.5, 10): 2.94, (0.5, 20): 2.57}
DEFAULT_CELLS = "0.3:40,0.4:10,0.4:20,0.4:40,0.4:100,0.5:7,0.5:10,0.5:20,0.6:7,0.6:10"


@dataclass
class Cell:
    """Measurements of one planner on one group of instances."""

    solved: int = 0
    total: int = 0
    action_ratio: list[float] = field(default_factory=list)
    path_ratio: list[float] = field(default_factory=list)
    paths: list[float] = field(default_factory=list)
    times: list[float] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)


def run(scene: Scene, planner: str, time_limit: float, seed: int, cell: Cell) -> float | None:
    """Plan ``scene``, check the plan, add it to ``cell``; the path length (None: no plan)."""
    bounds = lower_bounds(scene)
    t0 = time.perf_counter()
    result = plan(scene, planner=planner, seed=seed, time_limit=time_limit)
    elapsed = time.perf_counter() - t0
    cell.total += 1
    cell.times.append(elapsed)
    if result.plan is None:
        cell.failures.append(f"{scene.name}: {result.status.value}: {result.message}")
        return None
    check = validate(result.plan)
    if not check.valid:
        raise SystemExit(f"{planner} returned an invalid plan for {scene.name}: {check.reason}")
    m = plan_metrics(result.plan)
    cell.solved += 1
    cell.action_ratio.append(m.actions / max(1, bounds.action_bound))
    cell.path_ratio.append(m.path_length / bounds.direct_path if bounds.direct_path else 1.0)
    cell.paths.append(m.path_length)
    return m.path_length


def _mean(v: list[float]) -> str:
    return f"{statistics.fmean(v):.3f}" if v else "-"


def _max(v: list[float]) -> str:
    return f"{max(v):.3f}" if v else "-"


def row(label: str, c: Cell, reference: str = "") -> str:
    """One Markdown table row."""
    return (f"| {label} | {c.solved}/{c.total} | {_mean(c.action_ratio)} | "
            f"{_max(c.action_ratio)} | {_mean(c.path_ratio)} | {reference} | "
            f"{_mean(c.times)} | {_max(c.times)} |")


HEADER = ("| cell | solved | actions/bound | max | path/direct | TRLB path (target) | "
          "time s | max time s |\n|---|---|---|---|---|---|---|---|")


def main() -> None:
    """Run the benchmark and print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="instances per cell (seeds 0..R-1)")
    ap.add_argument("--time-limit", type=float, default=10.0, help="seconds per plan")
    ap.add_argument("--seed", type=int, default=0, help="planner seed")
    ap.add_argument("--cells", default=DEFAULT_CELLS, help="density:n pairs, comma-separated")
    ap.add_argument("--paper", action="store_true", help="also the 7-object paper-like scenes")
    ap.add_argument("--compare", default="", help="other planners, comma-separated")
    ap.add_argument("--planner", default="dependency", help="the planner measured")
    args = ap.parse_args()
    planners = [args.planner] + [p for p in args.compare.split(",") if p]
    wanted = {(float(d), int(n)) for d, n in (c.split(":") for c in args.cells.split(",") if c)}
    instances = [i for i in suites.suite("trlb", args.runs)
                 if (i.cell["density"], i.cell["n"]) in wanted]
    cells: dict[tuple[str, float, int], Cell] = {}
    for inst in instances:
        scene = inst.scene()
        key = (inst.cell["density"], inst.cell["n"])
        for p in planners:
            run(scene, p, args.time_limit, args.seed, cells.setdefault((p, *key), Cell()))
    print(f"TRLB-like discs, {args.runs} instances per cell, time limit {args.time_limit:g} s\n")
    print(HEADER)
    for (p, d, n), c in sorted(cells.items(), key=lambda kv: (kv[0][1], kv[0][2], kv[0][0])):
        ref = TRLB_PATH.get((d, n))
        text = f"{ref:.2f} ({0.75 * ref:.2f})" if ref else ""
        print(row(f"{p} D={d} n={n}", c, text))
    failures = [f for c in cells.values() for f in c.failures]
    if failures:
        print("\nNot solved:")
        for f in failures:
            print(f"- {f}")
    if args.paper:
        _paper(args, planners)


def _paper(args: argparse.Namespace, planners: list[str]) -> None:
    """The seven-object paper-like scenes against the greedy planner."""
    names = list(dict.fromkeys([*planners, "greedy"]))
    cells = {p: Cell() for p in names}
    gains: list[float] = []
    for inst in suites.suite("paper", args.runs):
        scene = inst.scene()
        paths = {p: run(scene, p, args.time_limit, args.seed, cells[p]) for p in names}
        ours, greedy = paths[args.planner], paths["greedy"]
        if ours is not None and greedy:
            gains.append(1.0 - ours / greedy)
    print(f"\nPaper-like 7-object scenes ({1 + 2 * args.runs} scenes)\n")
    print(HEADER)
    for p, c in cells.items():
        print(row(p, c))
    if gains:
        print(f"\n{args.planner} path vs greedy: {100 * statistics.fmean(gains):.1f} % shorter on "
              f"average (min {100 * min(gains):.1f} %, max {100 * max(gains):.1f} %, "
              f"{len(gains)} scenes)")


if __name__ == "__main__":
    main()
