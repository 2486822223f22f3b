"""Speed and reach of the exact planner, run on demand: ``python benchmarks/quality/exact.py``.

Prints two Markdown tables:

1. the bundled example (the paper's Fig. 1, 7 objects) at several candidate-set sizes: buffer
   candidates, precomputation and search time, actions, path, whether optimality over the
   candidate set was proven, and the proven lower bounds. For reference: the paper's GA best
   has 9 steps (its path of 2497 counts unknown extras), the contract's action bound is 8;
2. generated rectangle scenes (300 x 300, ``--sizes`` objects, densities 0.2 and 0.35, seeds
   ``0..--seeds-1``) with the default candidate set under ``--time-limit``: status, actions
   against the action bound, path against the proven path bound, node expansions and time.

Every plan is checked with :func:`rearrange.validate`. Wall-clock and CPU (process) times are both
shown: on a shared machine the wall time includes waiting for a core.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rearrange.api import example_scene
from rearrange.bounds import lower_bounds
from rearrange.generate import generate
from rearrange.planners import exact
from rearrange.scene import Scene
from rearrange.stop import make_stop
from rearrange.validation import validate


def run(scene: Scene, params: exact.Params, time_limit: float) -> dict[str, object]:
    """One exact run with its timings (candidate precomputation measured on its own first)."""
    w, c = time.perf_counter(), time.process_time()
    exact.candidate_set(scene, params, np.random.default_rng(0))
    pre_wall, pre_cpu = time.perf_counter() - w, time.process_time() - c
    w, c = time.perf_counter(), time.process_time()
    result = exact.plan(scene, make_stop(time_limit), np.random.default_rng(0), params)
    wall, cpu = time.perf_counter() - w, time.process_time() - c
    if result.plan is not None:
        v = validate(result.plan)
        assert v.valid, v.reason
    info = result.info
    return {
        "status": result.status.value,
        "actions": len(result.plan.actions) if result.plan is not None else None,
        "path": result.cost,
        "lb_actions": info.get("lower_bound_actions"),
        "lb_path": info.get("lower_bound_path"),
        "candidates": info["candidates"]["count"],
        "expansions": result.iterations,
        "pre": (pre_wall, pre_cpu),
        "total": (wall, cpu),
    }


def fmt(x: object, nd: int = 1) -> str:
    """A table cell."""
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.{nd}f}"
    return str(x)


def example_table(sizes: list[tuple[int, int]], time_limit: float) -> None:
    """Table 1: the bundled example at several candidate-set sizes."""
    scene = example_scene()
    bound = lower_bounds(scene).action_bound
    print(f"## Bundled example (7 objects; action bound {bound}; paper GA best: 9 steps)\n")
    print("| grid | samples | buffers | precompute s (wall/cpu) | total s (wall/cpu) | status "
          "| actions | path | lb actions | lb path | expansions |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for grid, samples in sizes:
        r = run(scene, exact.Params(grid=grid, samples=samples), time_limit)
        pre, tot = r["pre"], r["total"]
        assert isinstance(pre, tuple) and isinstance(tot, tuple)
        print(f"| {grid} | {samples} | {r['candidates']} | {pre[0]:.2f}/{pre[1]:.2f} "
              f"| {tot[0]:.2f}/{tot[1]:.2f} | {r['status']} | {fmt(r['actions'])} "
              f"| {fmt(r['path'], 2)} | {fmt(r['lb_actions'])} | {fmt(r['lb_path'], 2)} "
              f"| {r['expansions']} |")
    print()


def generated_table(ns: list[int], seeds: int, time_limit: float) -> None:
    """Table 2: generated scenes with the default candidate set."""
    print(f"## Generated rectangles, 300 x 300, default candidates, time limit {time_limit:g} s\n")
    print("| n | density | seed | status | actions | action bound | path | lb path | gap % "
          "| expansions | total s (wall/cpu) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    proven = total = 0
    for n in ns:
        for density in (0.2, 0.35):
            for seed in range(seeds):
                scene = generate(n, density, shape="rectangle", seed=seed, width=300, height=300)
                r = run(scene, exact.Params(), time_limit)
                tot = r["total"]
                assert isinstance(tot, tuple)
                path, lb = r["path"], r["lb_path"]
                gap = (100 * (path / lb - 1) if isinstance(path, float) and isinstance(lb, float)
                       and lb > 0 and path < float("inf") else None)
                total += 1
                proven += r["status"] == "optimal"
                print(f"| {n} | {density} | {seed} | {r['status']} | {fmt(r['actions'])} "
                      f"| {lower_bounds(scene).action_bound} | {fmt(path, 1)} | {fmt(lb, 1)} "
                      f"| {fmt(gap, 1)} | {r['expansions']} | {tot[0]:.2f}/{tot[1]:.2f} |")
    print(f"\nproven optimal over the candidate set: {proven}/{total}\n")


def main() -> None:
    """Parse the options and print both tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--sizes", default="4,6,8", help="object counts of the generated scenes")
    ap.add_argument("--example-only", action="store_true")
    args = ap.parse_args()
    example_table([(12, 16), (20, 32), (6, 64), (10, 64), (10, 256)], args.time_limit)
    if not args.example_only:
        generated_table([int(x) for x in args.sizes.split(",")], args.seeds, args.time_limit)


if __name__ == "__main__":
    main()
