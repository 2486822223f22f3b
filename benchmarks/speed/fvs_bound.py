"""The action bound's FVS on large scenes, run on demand: ``python benchmarks/speed/fvs_bound.py
[--n 1000] [--time-limit 5] [--seed 0]``.

For discs and rectangles at densities 0.3 and 0.4 (``rearrange.generate``, ``n`` objects in an
``n x n`` workspace): the giant strongly connected component of the dependency graph, its size
after the reductions, and ``minimum_fvs``'s set size, proven lower bound and time.
"""

from __future__ import annotations

import argparse
import time

import networkx as nx

from rearrange.bounds import dependency_graph, minimum_fvs
from rearrange.bounds.fvs import reduce_graph
from rearrange.generate import generate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print("| scene | giant component | after reductions | FVS size | lower bound | optimal | s |")
    print("|---|---|---|---|---|---|---|")
    for density in (0.3, 0.4):
        for shape in ("circle", "rectangle"):
            scene = generate(args.n, density, shape, args.seed, width=args.n, height=args.n)
            g = dependency_graph(scene)
            giant = max(nx.strongly_connected_components(g), key=len)
            succ = {v: set(g.successors(v)) & giant for v in giant}
            pred = {v: set(g.predecessors(v)) & giant for v in giant}
            reduce_graph(succ, pred)
            t = time.perf_counter()
            fvs = minimum_fvs(g, args.time_limit)
            dt = time.perf_counter() - t
            print(f"| {shape} D {density} | {len(giant)} | {len(succ)} | {fvs.size} | "
                  f"{fvs.lower_bound} | {fvs.optimal} | {dt:.1f} |", flush=True)


if __name__ == "__main__":
    main()
