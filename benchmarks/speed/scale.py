"""Large scenes, run on demand: ``python benchmarks/speed/scale.py [--n 1000] [--density 0.3]
[--shape circle] [--time-limit 60] [--size 1000]``.

One generated scene of ``n`` objects in a ``size x size`` workspace; prints the time of each
phase (generation, the first plan of the anytime stream, the final plan; wall and this process's
CPU time), the actions over the contract's action bound, the validator's verdict and the peak
resident memory.
"""

from __future__ import annotations

import argparse
import resource
import time

from rearrange import Plan, plan, validate
from rearrange.bounds import lower_bounds
from rearrange.generate import generate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--density", type=float, default=0.3)
    ap.add_argument("--shape", default="circle")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--size", type=float, default=1000.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    w0, c0 = time.perf_counter(), time.process_time()
    scene = generate(args.n, args.density, args.shape, args.seed, width=args.size,
                     height=args.size)
    w1, c1 = time.perf_counter(), time.process_time()
    print(f"n = {args.n}, density {args.density}, {args.shape}, {args.size:g} x {args.size:g}")
    print(f"generate: {w1 - w0:.1f} s wall, {c1 - c0:.1f} s CPU", flush=True)
    first: list[tuple[float, float, int]] = []

    def hear(p: Plan) -> None:
        if not first:
            first.append((time.perf_counter() - w1, time.process_time() - c1, len(p.actions)))

    res = plan(scene, "dependency", seed=0, time_limit=args.time_limit, on_plan=hear)
    w2, c2 = time.perf_counter(), time.process_time()
    if first:
        print(f"first plan: {first[0][0]:.1f} s wall, {first[0][1]:.1f} s CPU, "
              f"{first[0][2]} actions", flush=True)
    print(f"plan: {res.status.value}, {w2 - w1:.1f} s wall, {c2 - c1:.1f} s CPU, "
          f"{res.iterations} iterations", flush=True)
    if res.plan is not None:
        bound = lower_bounds(scene).action_bound
        ok = validate(res.plan).valid
        w3 = time.perf_counter()
        print(f"actions {len(res.plan.actions)} / bound {bound} = "
              f"{len(res.plan.actions) / bound:.4f}; valid {ok} ({w3 - w2:.1f} s to check)")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory {peak:.0f} MB")


if __name__ == "__main__":
    main()
