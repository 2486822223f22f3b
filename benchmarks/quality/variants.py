"""The variants on TRLB's own disc arrangements, run on demand (docs/variants.md):

    python benchmarks/quality/variants.py --trlb /work/trlb/disk_experiments/arrangements

Prints two Markdown tables:

1. ``--densities`` x ``--sizes``: the first ``--pairs`` instances of each TRLB folder
   (``trlb:DIR/D=x/n=y``, arrangement k -> k + 1) planned by ``dependency`` as they are
   (labelled) and with every disc in one class (interchangeable): solved, mean actions, buffer
   moves, path length and action bound over the instances both solved;
2. density ``--tray-density`` x ``--tray-sizes``: how many instances ``dependency`` solves
   without a tray and with a tray of 2 and of 5 disc-sized slots beside the table
   (``suites.disc_tray``; buffers still allowed on the table).

Every plan is checked by :func:`rearrange.validate` (the extended rules).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rearrange.api import plan
from rearrange.bounds import lower_bounds
from rearrange.experiments.suites import disc_tray, suite
from rearrange.generate import with_variants
from rearrange.scene import Scene
from rearrange.validation import validate


def solve(scene: Scene, time_limit: float, seed: int = 0) -> tuple[bool, int, int, float]:
    """``(solved, actions, buffer moves, path)`` of one validated dependency run."""
    r = plan(scene, planner="dependency", seed=seed, time_limit=time_limit)
    if r.plan is None or not r.solved:
        return False, 0, 0, 0.0
    v = validate(r.plan)
    if not v.valid:
        raise AssertionError(f"{scene.name}: invalid plan: {v.reason}")
    m = v.metrics
    return True, m.actions, m.buffer_moves, m.path_length


def mean(vals: list[float]) -> str:
    return f"{sum(vals) / len(vals):.1f}" if vals else "-"


def instances(root: Path, density: float, n: int, pairs: int) -> list[Scene]:
    folder = root / f"D={density:g}" / f"n={n}"
    return [inst.scene() for inst in suite(f"trlb:{folder}")[:pairs]]


def unlabeled_table(root: Path, densities: list[float], sizes: list[int], pairs: int,
                    time_limit: float) -> None:
    print("| D | n | solved labelled | solved unlabeled | actions lab / unl | buffer moves "
          "lab / unl | path lab / unl | action bound lab / unl |")
    print("|---|---|---|---|---|---|---|---|")
    for d in densities:
        for n in sizes:
            rows = []
            for sc in instances(root, d, n, pairs):
                un = with_variants(sc, classes=1)
                a, b = solve(sc, time_limit), solve(un, time_limit)
                rows.append((a, b, lower_bounds(sc, 1.0).action_bound,
                             lower_bounds(un, 1.0).action_bound))
            both = [r for r in rows if r[0][0] and r[1][0]]

            def pair(i: int, both: list[Any] = both) -> str:
                return f"{mean([r[0][i] for r in both])} / {mean([r[1][i] for r in both])}"

            print(f"| {d:g} | {n} | {sum(r[0][0] for r in rows)}/{len(rows)} | "
                  f"{sum(r[1][0] for r in rows)}/{len(rows)} | {pair(1)} | {pair(2)} | "
                  f"{pair(3)} | {mean([r[2] for r in both])} / {mean([r[3] for r in both])} |",
                  flush=True)


def tray_table(root: Path, density: float, sizes: list[int], pairs: int,
               time_limit: float) -> None:
    print("| D | n | instances | solved, no tray | tray of 2 slots | tray of 5 slots |")
    print("|---|---|---|---|---|---|")
    for n in sizes:
        scenes = instances(root, density, n, pairs)
        counts = []
        for slots in (0, 2, 5):
            ok = 0
            for sc in scenes:
                s = with_variants(sc, tray=disc_tray(sc, slots)) if slots else sc
                ok += solve(s, time_limit)[0]
            counts.append(ok)
        print(f"| {density:g} | {n} | {len(scenes)} | {counts[0]} | {counts[1]} | {counts[2]} |",
              flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trlb", type=Path, required=True, help="TRLB's arrangements folder")
    ap.add_argument("--densities", type=float, nargs="+", default=[0.3, 0.4, 0.5, 0.6])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 20])
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--tray-density", type=float, default=0.6)
    ap.add_argument("--tray-sizes", type=int, nargs="+", default=[20, 30, 40])
    ap.add_argument("--tray-pairs", type=int, default=10)
    ap.add_argument("--time-limit", type=float, default=3.0)
    ap.add_argument("--skip", choices=["unlabeled", "tray"], default=None)
    a = ap.parse_args()
    if a.skip != "unlabeled":
        unlabeled_table(a.trlb, a.densities, a.sizes, a.pairs, a.time_limit)
        print()
    if a.skip != "tray":
        tray_table(a.trlb, a.tray_density, a.tray_sizes, a.tray_pairs, a.time_limit)


if __name__ == "__main__":
    main()
