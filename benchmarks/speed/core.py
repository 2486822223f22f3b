"""Core speed benchmark, run on demand: ``python benchmarks/speed/core.py [--runs R]``.

Measures, and prints as a table with the targets:

1. one placement query, :meth:`rearrange.geometry.Layout.is_free`, against 100 objects
   (target < 50 us), split by how the query is answered: no bounding box hit, boxes hit but free,
   and a conflict;
2. validating a 100-action plan (target < 50 ms);
3. the greedy and clear-then-place planners on n = 7, 20, 50, 100 objects at density 0.3
   (rectangles by default, ``--shape`` to change; target: n = 100 in < 2 s);
4. the exact minimum feedback vertex set of the dependency graph, n = 100 discs at density 0.4
   (target < 5 s).

Every plan is checked with :func:`rearrange.validate`. Wall-clock and CPU (process) times are
both shown: on a shared machine the wall time includes waiting for a core, the CPU time is what
the code costs. Times are medians over ``--runs`` scenes (seeds 0..R-1) or repeats.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import TypeVar

import numpy as np

from rearrange import plan, validate
from rearrange.bounds import dependency_graph, minimum_fvs
from rearrange.generate import generate
from rearrange.geometry import Layout
from rearrange.plans import Plan

T = TypeVar("T")

@dataclass
class Row:
    """One line of the table."""

    what: str
    wall: float
    cpu: float
    unit: str
    target: str
    note: str = ""


def timed(fn: Callable[[], T]) -> tuple[float, float, T]:
    """``(wall s, cpu s, result)`` of one call."""
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - w, time.process_time() - c, out


def _query_all(layout: Layout, k: int, poses: list[np.ndarray]) -> list[bool]:
    return [layout.is_free(k, p) for p in poses]


def bench_is_free(repeats: int) -> list[Row]:
    """``Layout.is_free`` against 100 objects, per kind of answer."""
    scene = generate(100, 0.3, shape="rectangle", seed=0)
    layout = scene.layout()
    rng = np.random.default_rng(0)
    k = 0  # queries for object 0 ignore its own footprint: they are about the 99 others
    ws = scene.workspace
    r = scene.bodies[k].radius
    poses = np.column_stack([rng.uniform(ws.xmin + r, ws.xmax - r, 20000),
                             rng.uniform(ws.ymin + r, ws.ymax - r, 20000),
                             rng.uniform(-180, 180, 20000)])
    kinds: dict[str, list[np.ndarray]] = {"no box hit": [], "boxes hit, free": [], "conflict": []}
    b = np.array([layout.bodies[j].bounds(layout.poses[j][None, :])[0] for j in range(1, scene.n)])
    for p in poses:
        box = scene.bodies[k].bounds(p[None, :])[0]
        hit = ((b[:, 0] < box[2]) & (b[:, 2] > box[0]) & (b[:, 1] < box[3])
               & (b[:, 3] > box[1])).any()
        kind = "conflict" if not layout.is_free(k, p) else (
            "boxes hit, free" if hit else "no box hit")
        if len(kinds[kind]) < 300:
            kinds[kind].append(p)
        if all(len(v) >= 300 for v in kinds.values()):
            break
    rows = []
    for kind, ps in kinds.items():
        walls, cpus = [], []
        for _ in range(repeats):
            w, c, _ = timed(partial(_query_all, layout, k, ps))
            walls.append(w / len(ps))
            cpus.append(c / len(ps))
        rows.append(Row(f"is_free vs 100 objects: {kind}", statistics.median(walls) * 1e6,
                        statistics.median(cpus) * 1e6, "us", "< 50 us", f"{len(ps)} queries"))
    return rows


def hundred_action_plan() -> Plan:
    """A valid plan of exactly 100 actions: greedy on sparse 100-object scenes (no buffers)."""
    for seed in range(50):
        scene = generate(100, 0.05, shape="rectangle", seed=seed)
        result = plan(scene, "greedy", seed=0, time_limit=30.0)
        if result.plan is not None and len(result.plan) == 100:
            return result.plan
    raise RuntimeError("no 100-action greedy plan found on 50 sparse scenes")


def bench_validate(repeats: int) -> Row:
    """``validate`` on a 100-action plan."""
    p = hundred_action_plan()
    walls, cpus = [], []
    for _ in range(repeats):
        w, c, v = timed(lambda: validate(p))
        assert v.valid
        walls.append(w)
        cpus.append(c)
    return Row("validate a 100-action plan", statistics.median(walls) * 1e3,
               statistics.median(cpus) * 1e3, "ms", "< 50 ms")


def bench_planners(runs: int, shape: str) -> list[Row]:
    """Greedy and clear-then-place on n = 7, 20, 50, 100 objects at density 0.3."""
    rows = []
    for planner in ("greedy", "clear-then-place"):
        for n in (7, 20, 50, 100):
            walls, cpus, solved, actions = [], [], 0, []
            for seed in range(runs):
                scene = generate(n, 0.3, shape=shape, seed=seed)
                w, c, res = timed(partial(plan, scene, planner, seed=0, time_limit=60.0))
                walls.append(w)
                cpus.append(c)
                if res.plan is not None:
                    assert validate(res.plan).valid
                    solved += 1
                    actions.append(len(res.plan))
            target = "< 2 s" if n == 100 else ""
            act = f", median {statistics.median(actions):g} actions" if actions else ""
            rows.append(Row(f"{planner}, n={n} {shape}s, d=0.3", statistics.median(walls),
                            statistics.median(cpus), "s", target,
                            f"{solved}/{runs} solved{act}"))
    return rows


def bench_fvs(runs: int) -> Row:
    """Exact minimum FVS on the dependency graph of n = 100 discs at density 0.4."""
    walls, cpus, notes = [], [], []
    for seed in range(runs):
        graph = dependency_graph(generate(100, 0.4, shape="circle", seed=seed))
        w, c, fvs = timed(partial(minimum_fvs, graph, time_limit=30.0))
        walls.append(w)
        cpus.append(c)
        notes.append(f"|E|={graph.number_of_edges()} fvs={fvs.size}"
                     f"{'' if fvs.optimal else ' (not proven)'}")
    return Row("exact FVS, n=100 discs, density 0.4", statistics.median(walls),
               statistics.median(cpus), "s", "< 5 s", "; ".join(notes))


def main() -> None:
    """Run every benchmark and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="scenes (seeds) or repeats per figure")
    ap.add_argument("--shape", default="rectangle", help="object shape for the planner rows")
    args = ap.parse_args()
    rows = bench_is_free(max(args.runs, 5))
    rows.append(bench_validate(max(args.runs, 5)))
    rows += bench_planners(args.runs, args.shape)
    rows.append(bench_fvs(args.runs))
    print(f"| {'what':<44} | {'wall':>9} | {'cpu':>9} | unit | target  | note")
    print(f"|{'-' * 46}|{'-' * 11}|{'-' * 11}|------|---------|------")
    for r in rows:
        print(f"| {r.what:<44} | {r.wall:>9.3f} | {r.cpu:>9.3f} | {r.unit:<4} | {r.target:<7} "
              f"| {r.note}")


if __name__ == "__main__":
    main()
