"""Perception accuracy benchmark, run on demand: ``python benchmarks/bench_perceive.py``.

Generated scenes (:func:`rearrange.generate.generate`, every shape kind, densities 0.1-0.4) are
drawn as start/goal image pairs by :func:`rearrange.perceive.render_pair` under three camera
conditions (``clean``, ``moderate``, ``harsh``), plus a ``touching`` variant (moderate camera,
every object pushed against its nearest neighbour in both arrangements), then perceived and
compared with the true scene (:func:`rearrange.perceive.accuracy.accuracy`). Every perceived
scene is also planned and the plan validated.

Prints one Markdown row per condition, shape and density: pairs, objects, found, matched, right
shape kind, position error (mean and max, % of the workspace width), heading error (mean and max,
degrees, modulo symmetry), footprint IoU (mean and min), and the share of objects within the
targets (position < 0.5 % of the width and heading < 2 degrees).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely

SHAPES = ("rectangle", "circle", "ellipse", "polygon", "mixed")
DENSITIES = (0.1, 0.2, 0.3, 0.4)


@dataclass(frozen=True)
class Job:
    shape: str
    density: float
    seed: int
    condition: str  # clean, moderate, harsh, touching


def touching(scene: Any) -> Any:
    """The scene with every object pushed (bisection) against its nearest neighbour."""
    from rearrange.perceive.render import world_outline
    from rearrange.scene import Scene

    ws = scene.workspace
    data = scene.to_dict()
    gap = 1e-6 * ws.width
    for which in ("start", "goal"):
        objs = data["objects"]
        shapes = [o.shape for o in scene.objects]

        def fp(k: int, pose: dict[str, float], shapes: list[Any] = shapes) -> shapely.Polygon:
            return shapely.Polygon(world_outline(shapes[k], pose["x"], pose["y"], pose["theta"]))

        for k in range(len(objs)):
            me = objs[k][which]
            others = [fp(j, objs[j][which]) for j in range(len(objs)) if j != k]
            d = [
                math.hypot(o[which]["x"] - me["x"], o[which]["y"] - me["y"])
                for j, o in enumerate(objs)
                if j != k
            ]
            if not d:
                continue
            j = int(np.argmin(d))
            tgt = [o for jj, o in enumerate(objs) if jj != k][j][which]
            ux, uy = (tgt["x"] - me["x"]) / d[j], (tgt["y"] - me["y"]) / d[j]

            def ok(
                t: float,
                me: dict[str, float] = me,
                ux: float = ux,
                uy: float = uy,
                others: list[shapely.Polygon] = others,
                k: int = k,
            ) -> bool:
                g = fp(k, {"x": me["x"] + t * ux, "y": me["y"] + t * uy, "theta": me["theta"]})
                x0, y0, x1, y1 = g.bounds
                if x0 < ws.xmin or y0 < ws.ymin or x1 > ws.xmax or y1 > ws.ymax:
                    return False
                return all(g.distance(o) > gap for o in others)

            lo, hi = 0.0, d[j]
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if ok(mid):
                    lo = mid
                else:
                    hi = mid
            me["x"] += lo * ux
            me["y"] += lo * uy
    return Scene.from_dict(data)


def run_job(job: Job, n: int, size: int) -> dict[str, Any]:
    from rearrange import plan, validate
    from rearrange.generate import generate
    from rearrange.perceive import perceive, render_pair
    from rearrange.perceive.accuracy import accuracy

    scene = generate(n, job.density, shape=job.shape, seed=job.seed)
    cond = job.condition
    if cond == "touching":
        scene = touching(scene)
        cond = "moderate"
    a, b = render_pair(scene, cond, seed=job.seed, size=size)
    t0 = time.process_time()
    ws = scene.workspace
    try:
        res = perceive(np.asarray(a), np.asarray(b), workspace=(ws.xmin, ws.ymin, ws.xmax, ws.ymax))
    except Exception as exc:  # a benchmark reports failures instead of stopping
        return {"job": job, "error": f"{type(exc).__name__}: {exc}", "n": n}
    cpu = time.process_time() - t0
    acc = accuracy(res.scene, scene)
    planned = plan(res.scene, seed=0, time_limit=2.0)
    valid = planned.plan is not None and validate(planned.plan).valid
    return {
        "job": job,
        "acc": acc,
        "cpu": cpu,
        "valid": valid,
        "warnings": len(res.warnings),
        "n": n,
    }


def _row(label: list[str], rows: list[dict[str, Any]], width: float) -> str:
    ok = [r for r in rows if "acc" in r]
    objs = sum(r["n"] for r in rows)
    found = sum(r["acc"].found for r in ok)
    matched = sum(r["acc"].matched for r in ok)
    kind = sum(r["acc"].kind_right for r in ok)
    pos = np.array([p for r in ok for p in r["acc"].position_errors]) / width * 100
    head = np.array([h for r in ok for h in r["acc"].heading_errors])
    iou = np.array([v for r in ok for v in r["acc"].ious])
    valid = sum(bool(r.get("valid")) for r in rows)
    within = (np.mean(pos < 0.5) * 100) if pos.size else float("nan")
    hwithin = (np.mean(head < 2.0) * 100) if head.size else float("nan")

    def f(a: np.ndarray, fn: Any, d: int = 3) -> str:
        return f"{fn(a):.{d}f}" if a.size else "-"

    return (
        f"| {' | '.join(label)} | {len(rows)} | {objs} | {100 * found / objs:.1f} | "
        f"{100 * matched / objs:.1f} | {100 * kind / max(matched, 1):.1f} | "
        f"{f(pos, np.mean)} | {f(pos, np.max)} | {f(head, np.mean, 2)} | {f(head, np.max, 2)} | "
        f"{f(iou, np.mean, 4)} | {f(iou, np.min, 4)} | {within:.1f} / {hwithin:.1f} | "
        f"{valid}/{len(rows)} |"
    )


HEADER = (
    "| condition | shape | density | pairs | objects | found % | matched % | kind % | "
    "pos mean %W | pos max %W | head mean ° | head max ° | IoU mean | IoU min | "
    "in target pos/head % | plan valid |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=9, help="scenes per shape and density (moderate)")
    ap.add_argument(
        "--extra-seeds",
        type=int,
        default=1,
        help="scenes per shape and density for clean and harsh",
    )
    ap.add_argument(
        "--touching-seeds",
        type=int,
        default=2,
        help="scenes per shape and density with touching objects",
    )
    ap.add_argument("--objects", type=int, default=8)
    ap.add_argument("--size", type=int, default=500, help="image size in px (longer side)")
    ap.add_argument("--workers", type=int, default=max(1, (os.cpu_count() or 1)))
    ap.add_argument("--shapes", default=",".join(SHAPES))
    args = ap.parse_args()
    jobs = []
    for shape in args.shapes.split(","):
        for d in DENSITIES:
            for s in range(args.seeds):
                jobs.append(Job(shape, d, s, "moderate"))
            for cond in ("clean", "harsh"):
                for s in range(args.extra_seeds):
                    jobs.append(Job(shape, d, s, cond))
            for s in range(args.touching_seeds):
                jobs.append(Job(shape, d, s, "touching"))
    t0 = time.time()
    results = []
    with ProcessPoolExecutor(args.workers) as ex:
        it = ex.map(run_job, jobs, [args.objects] * len(jobs), [args.size] * len(jobs), chunksize=2)
        for k, r in enumerate(it, start=1):
            results.append(r)
            if k % 10 == 0 or k == len(jobs):  # progress on stderr, the table on stdout
                print(f"{k}/{len(jobs)} pairs, {time.time() - t0:.0f} s", file=sys.stderr)
    width = 1000.0
    print(
        f"{len(jobs)} image pairs, {args.objects} objects each, {args.size} px images, "
        f"{time.time() - t0:.0f} s wall, perceive CPU median "
        f"{np.median([r['cpu'] for r in results if 'cpu' in r]):.2f} s per pair\n"
    )
    print(HEADER)
    for cond in ("clean", "moderate", "harsh", "touching"):
        for shape in args.shapes.split(","):
            for d in DENSITIES:
                rows = [
                    r
                    for r in results
                    if r["job"].condition == cond
                    and r["job"].shape == shape
                    and r["job"].density == d
                ]
                if rows:
                    print(_row([cond, shape, f"{d:.1f}"], rows, width))
    print("\nSummary by condition (density <= 0.3 | density 0.4):\n")
    print(HEADER.replace("| shape | density |", "| shape | densities |"))
    for cond in ("clean", "moderate", "harsh", "touching"):
        for label, dens in (("<= 0.3", (0.1, 0.2, 0.3)), ("0.4", (0.4,))):
            rows = [r for r in results if r["job"].condition == cond and r["job"].density in dens]
            if rows:
                print(_row([cond, "all", label], rows, width))
    print("\nPairs with an object missed or a pose out of target (position >= 0.5 % of the "
          "width or heading >= 2 degrees):\n")
    print("| condition | shape | density | seed | found | matched | pos max %W | head max ° |")
    print("|---|---|---|---|---|---|---|---|")
    for r in results:
        if "acc" not in r:
            continue
        acc, job = r["acc"], r["job"]
        pos = np.array(acc.position_errors) / width * 100
        head = np.array(acc.heading_errors)
        if acc.found < r["n"] or acc.matched < r["n"] or (pos >= 0.5).any() or (head >= 2).any():
            print(f"| {job.condition} | {job.shape} | {job.density:.1f} | {job.seed} | "
                  f"{acc.found}/{r['n']} | {acc.matched}/{r['n']} | {pos.max(initial=0):.3f} | "
                  f"{head.max(initial=0):.2f} |")
    errors = [r for r in results if "error" in r]
    for r in errors:
        print(f"error: {r['job']}: {r['error']}")


if __name__ == "__main__":
    main()
