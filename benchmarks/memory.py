"""Peak memory (RSS) of ``rearrange plan`` at n = 1,000 and of a 200-instance bench with 2
workers, measured from outside: the process tree is sampled every 0.1 s with psutil (the peak is
the largest sum over the tree, so a pool's workers count together with their parent).

    python benchmarks/memory.py --limit-plan-mb 600 --limit-bench-mb 1500

Exits 1 when a peak exceeds its limit: a guard, run on demand (not a timed unit test).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

EXE = str(Path(sys.executable).parent / "rearrange")


def peak_rss(cmd: list[str], interval: float = 0.1) -> tuple[int, float, float]:
    """(exit code, peak RSS of the process tree in MB, seconds); stderr goes to ours."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL)
    root = psutil.Process(proc.pid)
    peak = 0
    while proc.poll() is None:
        try:
            tree = [root, *root.children(recursive=True)]
            total = 0
            for p in tree:
                with contextlib.suppress(psutil.NoSuchProcess):
                    total += p.memory_info().rss
            peak = max(peak, total)
        except psutil.NoSuchProcess:
            break
        time.sleep(interval)
    return proc.wait(), peak / 2**20, time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=1000)
    ap.add_argument("--planner", default="greedy")
    ap.add_argument("--density", type=float, default=0.3)
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--bench-runs", type=int, default=17, help="per cell (12 cells: 204)")
    ap.add_argument("--limit-plan-mb", type=float, default=None)
    ap.add_argument("--limit-bench-mb", type=float, default=None)
    ap.add_argument("--skip-bench", action="store_true")
    args = ap.parse_args(argv)
    figures: dict[str, object] = {}
    bad = False
    with tempfile.TemporaryDirectory() as tmp:
        scene = Path(tmp) / "scene.json"
        code, mb, s = peak_rss([EXE, "generate", "-n", str(args.objects), "-d", str(args.density),
                                "--shape", "rectangle", "-o", str(scene)])
        figures["generate"] = {"exit": code, "peak_rss_mb": round(mb, 1), "seconds": round(s, 1)}
        code, mb, s = peak_rss([EXE, "plan", str(scene), "-p", args.planner, "-t",
                                str(args.time_limit), "-q", "-o", str(Path(tmp) / "plan.json")])
        figures["plan"] = {"objects": args.objects, "density": args.density,
                           "planner": args.planner, "exit": code,
                           "peak_rss_mb": round(mb, 1), "seconds": round(s, 1)}
        if code != 0 or (args.limit_plan_mb and mb > args.limit_plan_mb):
            bad = True
        if not args.skip_bench:
            out = Path(tmp) / "bench"
            code, mb, s = peak_rss([EXE, "bench", "--suite", "rectangles", "--runs",
                                    str(args.bench_runs), "--planners", "greedy", "-t", "1",
                                    "--workers", "2", "-o", str(out)])
            lines = (out / "results.jsonl").read_text().count("\n") if out.exists() else 0
            figures["bench"] = {"instances": 12 * args.bench_runs, "records": lines,
                                "workers": 2, "exit": code, "peak_rss_mb": round(mb, 1),
                                "seconds": round(s, 1)}
            if code not in (0, 1) or (args.limit_bench_mb and mb > args.limit_bench_mb):
                bad = True
    print(json.dumps(figures), flush=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
