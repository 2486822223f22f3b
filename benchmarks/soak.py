"""Soak test (not in CI): plan generated scenes in a loop for hours and check every plan.

Each round draws a scene (size, density, shape) from one seeded generator, plans it with the next
planner of ``--planners`` under a short time limit, and checks the plan with
:func:`rearrange.validate`. Failures (an invalid plan, a planner exception, a plan that does not
survive a save/load round trip) are appended to ``--failures`` as JSON lines with the seed that
reproduces them. A summary line is printed every ``--report`` seconds and at the end.

    nice -n 19 python benchmarks/soak.py --hours 2 --failures soak-failures.jsonl
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

from rearrange import Plan, plan, validate
from rearrange.errors import InputError
from rearrange.generate import generate

SHAPES = ("rectangle", "circle", "ellipse", "polygon", "mixed")


def one_round(k: int, seed: int, planner: str, time_limit: float,
              tmp: Path) -> dict[str, object]:
    """Draw, plan, check one scene; the record says what happened."""
    rng = np.random.default_rng([seed, k])
    n = int(rng.integers(3, 31))
    density = float(rng.uniform(0.05, 0.4))
    shape = SHAPES[int(rng.integers(len(SHAPES)))]
    scene_seed = int(rng.integers(2**31))
    rec: dict[str, object] = {"round": k, "planner": planner, "n": n, "density": round(density, 3),
                              "shape": shape, "scene_seed": scene_seed}
    try:
        scene = generate(n, density, shape=shape, seed=scene_seed)
    except InputError as exc:  # a density the generator cannot reach for these shapes
        rec["outcome"] = "skipped"
        rec["message"] = str(exc)
        return rec
    try:
        result = plan(scene, planner, seed=scene_seed, time_limit=time_limit)
    except Exception:  # the soak's point: a planner exception is a finding, not a crash
        rec["outcome"] = "failure"
        rec["message"] = traceback.format_exc(limit=3)
        return rec
    if result.plan is None:
        rec["outcome"] = f"no plan ({result.status.value})"
        return rec
    check = validate(result.plan)
    if not check.valid:
        rec["outcome"] = "failure"
        rec["message"] = f"invalid plan: {check.reason}"
        return rec
    path = tmp / "plan.json"
    result.plan.save(path)
    again = validate(Plan.load(path))
    if not again.valid or again.metrics.path_length != check.metrics.path_length:
        rec["outcome"] = "failure"
        rec["message"] = f"save/load changed the verdict: {again.reason}"
        return rec
    rec["outcome"] = "checked"
    rec["actions"] = check.metrics.actions
    return rec


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=2.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--planners", default="greedy,clear-then-place,dependency,constructive")
    ap.add_argument("--time-limit", type=float, default=1.0)
    ap.add_argument("--failures", type=Path, default=Path("soak-failures.jsonl"))
    ap.add_argument("--report", type=float, default=300.0, help="seconds between summaries")
    args = ap.parse_args(argv)
    names = [p for p in args.planners.split(",") if p]
    t0 = time.monotonic()
    end = t0 + args.hours * 3600
    counts: dict[str, int] = {}
    last = t0
    k = 0
    with tempfile.TemporaryDirectory() as tmp:
        while time.monotonic() < end:
            rec = one_round(k, args.seed, names[k % len(names)], args.time_limit, Path(tmp))
            outcome = str(rec["outcome"])
            key = "no plan" if outcome.startswith("no plan") else outcome
            counts[key] = counts.get(key, 0) + 1
            if outcome == "failure":
                with args.failures.open("a") as fh:
                    fh.write(json.dumps(rec) + "\n")
            k += 1
            now = time.monotonic()
            if now - last >= args.report:
                last = now
                _summary(counts, now - t0, final=False)
    _summary(counts, time.monotonic() - t0, final=True)
    return 1 if counts.get("failure") else 0


def _summary(counts: dict[str, int], seconds: float, final: bool) -> None:
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"final": final, "seconds": round(seconds, 1), "rounds": sum(counts.values()),
                      **counts, "peak_rss_mb": round(rss, 1)}), flush=True)


if __name__ == "__main__":
    sys.exit(main())
