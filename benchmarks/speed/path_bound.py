"""Time of the any-size path bound, run on demand: ``python benchmarks/speed/path_bound.py``.

For generated scenes (discs, rectangles, mixed; densities 0.3 and 0.5; n = 20, 40, 100) prints
one Markdown row: the robust dependency graph's time, the assignment bound's time for
``actions = n_misplaced + |FVS|`` and for 10 more (median of ``--repeat`` runs, seconds), the
assignment bound over ``direct_path``, and ``path_bound``'s time for the fewest actions (one
run), its method and its value over the assignment bound (the events bound's gain, when it is
the one).
"""

from __future__ import annotations

import argparse
import statistics
import time


def main() -> None:
    from rearrange.bounds import minimum_fvs
    from rearrange.bounds.path import assignment_bound, path_bound, robust_graph
    from rearrange.generate import generate
    from rearrange.metrics import direct_path

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--sizes", default="20,40,100")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print("| shape | density | n | graph s | bound s (A = m + FVS) | bound s (A + 10) "
          "| bound / direct | path_bound s | method | path_bound / assignment |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for shape in ("circle", "rectangle", "mixed"):
        for density in (0.3, 0.5):
            for n in (int(x) for x in args.sizes.split(",")):
                scene = generate(n, density, shape, 0)
                t = time.perf_counter()
                g = robust_graph(scene)
                t_graph = time.perf_counter() - t
                m = int(scene.misplaced.sum())
                actions = m + minimum_fvs(g, 2.0).size
                times: dict[int, list[float]] = {actions: [], actions + 10: []}
                value = None
                for a in times:
                    for _ in range(args.repeat):
                        t = time.perf_counter()
                        v = assignment_bound(scene, a, g)
                        times[a].append(time.perf_counter() - t)
                        value = v if a == actions else value
                med = [statistics.median(ts) for ts in times.values()]
                ratio = "-" if value is None else f"{value / direct_path(scene):.3f}"
                t = time.perf_counter()
                pb = path_bound(scene, actions, g)
                t_pb = time.perf_counter() - t
                gain = "-" if pb is None or not value else f"{pb.value / value:.4f}"
                method = "-" if pb is None else pb.method
                print(f"| {shape} | {density} | {n} | {t_graph:.3f} | {med[0]:.3f} "
                      f"| {med[1]:.3f} | {ratio} | {t_pb:.2f} | {method} | {gain} |")


if __name__ == "__main__":
    main()
