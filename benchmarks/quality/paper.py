"""Speed and quality of the paper's planner on the bundled example (sections 2.3, 2.4, 3).

Prints: the raster's footprint rasterisation cost (numpy centre sampling, as used, against
pillow's ``ImageDraw.polygon``, rejected for its boundary rule); the constructive heuristic's time
and plan-length spread (the paper reports 11-18 steps); the GA's time per 300-iteration run and
its improvement over the best constructive plan; the projected cost of the paper's Fig. 7 sweep
(1210 runs) on two cores. CPU times are per process (``time.process_time``), so they stay
meaningful on a shared machine.

Run: ``python benchmarks/quality/paper.py [--seeds N] [--iterations N]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from rearrange.api import example_scene
from rearrange.planners import constructive, ga
from rearrange.raster import Grid
from rearrange.stop import make_stop
from rearrange.validation import validate


def bench_raster(repeats: int = 300) -> None:
    """Microseconds per footprint: numpy centre sampling vs pillow polygons."""
    from PIL import Image, ImageDraw

    scene = example_scene()
    grid = Grid.for_scene(scene)
    outlines = [b.outline(*scene.starts[k]) for k, b in enumerate(scene.bodies)]
    t = time.process_time()
    for _ in range(repeats):
        for o in outlines:
            grid.cells(o)
    numpy_us = (time.process_time() - t) / (repeats * len(outlines)) * 1e6

    def pillow(o: np.ndarray) -> np.ndarray:
        u = (o[:, 0] - grid.xmin) / grid.cell - 0.5
        v = (o[:, 1] - grid.ymin) / grid.cell - 0.5
        j0, i0 = int(np.ceil(u.min())), int(np.ceil(v.min()))
        w, h = int(np.floor(u.max())) - j0 + 1, int(np.floor(v.max())) - i0 + 1
        img = Image.new("1", (w, h), 0)
        ImageDraw.Draw(img).polygon(list(zip(u - j0, v - i0, strict=True)), fill=1)
        return np.asarray(img)

    t = time.process_time()
    for _ in range(repeats):
        for o in outlines:
            pillow(o)
    pillow_us = (time.process_time() - t) / (repeats * len(outlines)) * 1e6
    counts = [len(grid.cells(o)) for o in outlines]
    pil = [int(pillow(o).sum()) for o in outlines]
    off = sum(abs(a - b) for a, b in zip(counts, pil, strict=True)) / sum(counts)
    print(f"raster: numpy {numpy_us:.1f} us/footprint, pillow {pillow_us:.1f} us/footprint "
          f"(pillow's cell count differs by {100 * off:.1f} %)")


def bench_planners(seeds: int, iterations: int) -> None:
    """Constructive and GA on the example, one run per seed."""
    scene = example_scene()
    c_cpu, g_cpu, c_best, g_best, g_steps = [], [], [], [], []
    lengths: list[int] = []
    for seed in range(seeds):
        t = time.process_time()
        c = constructive.plan(scene, make_stop(), np.random.default_rng(seed),
                              constructive.Params())
        c_cpu.append(time.process_time() - t)
        assert c.plan is not None and validate(c.plan).valid
        lengths += [len(p) for p in c.info["population"]]
        c_best.append(c.cost)
        t = time.process_time()
        g = ga.plan(scene, make_stop(), np.random.default_rng(seed),
                    ga.Params(iterations=iterations))
        g_cpu.append(time.process_time() - t)
        assert g.plan is not None and validate(g.plan).valid
        g_best.append(g.cost)
        g_steps.append(len(g.plan))
    gain = [1 - g / c for g, c in zip(g_best, c_best, strict=True)]
    print(f"constructive: {statistics.mean(c_cpu):.3f} s CPU per run (max {max(c_cpu):.3f}); "
          f"plan lengths {min(lengths)}-{max(lengths)} steps, mean {statistics.mean(lengths):.1f} "
          f"over {len(lengths)} plans; best path mean {statistics.mean(c_best):.1f}")
    print(f"ga ({iterations} iterations, constructive start included): "
          f"{statistics.mean(g_cpu):.3f} s CPU per run (max {max(g_cpu):.3f}); best path mean "
          f"{statistics.mean(g_best):.1f} (min {min(g_best):.1f}), steps "
          f"{min(g_steps)}-{max(g_steps)}; improvement over the best constructive plan "
          f"{100 * statistics.mean(gain):.1f} % (min {100 * min(gain):.1f} %)")
    sweep = 1210 * statistics.mean(g_cpu) / 2
    print(f"Fig. 7 sweep (1210 runs) projected on 2 cores: {sweep / 60:.1f} min")


def main() -> None:
    """Parse arguments and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--iterations", type=int, default=300)
    args = ap.parse_args()
    bench_raster()
    bench_planners(args.seeds, args.iterations)


if __name__ == "__main__":
    main()
