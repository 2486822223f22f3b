"""Mutate valid plans and compare ``rearrange.validate`` with the independent reference checker
(tests/validator_attack.py, exact for every shape, ellipse-curve pairs bracketed): verdict and
failing step, wherever the reference is decisive.

    nice -n 19 python benchmarks/validator_attack.py --mutations 100000 --base 30
    python benchmarks/validator_attack.py --mutations 2000 --kinds touch \\
        --touch-factors 0.999,0.9999,1.0001,1.001

Prints counts (decided, undecided, the undecided per mutation kind, agreements, disagreements);
disagreements go to ``--failures`` with the base plan index and seed that reproduce them.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import validator_attack as V


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mutations", type=int, default=100_000)
    ap.add_argument("--base", type=int, default=30, help="valid base plans to mutate")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-seconds", type=float, default=None)
    ap.add_argument("--failures", type=Path, default=Path("validator-disagreements.jsonl"))
    ap.add_argument("--report", type=float, default=300.0)
    ap.add_argument("--kinds", default=None,
                    help="comma-separated mutation kinds to draw from (default: all of "
                         "validator_attack.MUTATIONS), e.g. touch")
    ap.add_argument("--touch-factors", default=None,
                    help="comma-separated factors of the tolerance for touch (default: "
                         "validator_attack.TOUCH_FACTORS)")
    args = ap.parse_args(argv)
    t0 = last = time.monotonic()
    base = V.base_plans(args.base, seed=args.seed)
    kinds = tuple(args.kinds.split(",")) if args.kinds else V.MUTATIONS
    if args.touch_factors:
        V.TOUCH_FACTORS = tuple(float(f) for f in args.touch_factors.split(","))
    counts: Counter[str] = Counter()
    for i in range(args.mutations):
        if args.max_seconds is not None and time.monotonic() - t0 > args.max_seconds:
            break
        seed = args.seed * 10**9 + i
        rng = np.random.default_rng(seed)
        kind, m = V.mutate(base[i % len(base)], rng, kinds)
        ref = V.check(m)
        counts["mutations"] += 1
        if not ref.decided:
            counts["undecided"] += 1
            counts[f"undecided:{kind}"] += 1
            continue
        got = V.validator_verdict(m)
        counts["decided"] += 1
        counts["valid" if ref.valid else "invalid"] += 1
        if ref.valid == got[0] and ref.step == got[1]:
            counts["agree"] += 1
        else:
            counts["disagree"] += 1
            with args.failures.open("a") as fh:
                fh.write(json.dumps({"base": i % len(base), "seed": seed, "kind": kind,
                                     "reference": [ref.valid, ref.step, ref.reason],
                                     "validate": list(got)}) + "\n")
        if time.monotonic() - last > args.report:
            last = time.monotonic()
            print(json.dumps({"final": False, "seconds": round(last - t0, 1), **counts}),
                  flush=True)
    print(json.dumps({"final": True, "seconds": round(time.monotonic() - t0, 1), **counts}),
          flush=True)
    return 1 if counts["disagree"] else 0


if __name__ == "__main__":
    sys.exit(main())
