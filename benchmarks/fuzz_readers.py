"""Fuzz every reader through the CLI in-process: N mutated inputs per reader (default 100,000).

Counts per reader: cases, exit codes, contract problems (traceback, exit code outside 0/1/2, more
than one stderr line, slower than 2 s, files written on failure) and the slowest case. Problems
are appended to ``--failures`` with the mutation steps that reproduce them
(``tests/fuzzing.py``: ``mutate(base_documents()[kind], steps)``). ``--max-seconds`` stops early;
the printed counts are the cases actually run. ``--jobs N`` splits every reader's cases over N
processes (each from its own seed) and prints the merged counts.

    nice -n 19 python benchmarks/fuzz_readers.py --cases 100000 --jobs 2 \\
        --failures fuzz-failures.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import fuzzing as F

Stats = dict[str, dict[str, Any]]


def run_slice(kinds: list[str], cases: int, seed: int | list[int], max_seconds: float | None,
              report: float, failures: Path, worker: int | None = None) -> Stats:
    """``cases`` cases per reader from ``default_rng(seed)``: the counts; each problem is
    appended to ``failures`` as it is found (one short line: parallel slices may share it)."""
    base = F.base_documents()
    rng = np.random.default_rng(seed)
    stats: Stats = {k: {"cases": 0, "codes": {}, "problems": 0, "slowest_s": 0.0} for k in kinds}
    t0 = last = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "case"
        for i in range(cases * len(kinds)):
            if max_seconds is not None and time.monotonic() - t0 > max_seconds:
                break
            kind = kinds[i % len(kinds)]
            steps = F.random_steps(rng)
            r = F.run_case(kind, F.mutate(base[kind], steps), folder)
            s = stats[kind]
            s["cases"] += 1
            s["codes"][str(r.code)] = s["codes"].get(str(r.code), 0) + 1
            s["slowest_s"] = round(max(s["slowest_s"], r.seconds), 3)
            if r.problem:
                s["problems"] += 1
                with failures.open("a") as fh:
                    fh.write(json.dumps({"kind": kind, "steps": steps, "problem": r.problem})
                             + "\n")
            if time.monotonic() - last > report:
                last = time.monotonic()
                _print(stats, last - t0, final=False, worker=worker)
    return stats


def _slice(job: tuple[list[str], int, list[int], float | None, float, Path, int]) -> Stats:
    return run_slice(*job)


def merge(parts: list[Stats]) -> Stats:
    """One summary of several slices' counts (cases and codes added, the slowest kept)."""
    out: Stats = {}
    for part in parts:
        for kind, s in part.items():
            m = out.setdefault(kind, {"cases": 0, "codes": {}, "problems": 0, "slowest_s": 0.0})
            m["cases"] += s["cases"]
            m["problems"] += s["problems"]
            m["slowest_s"] = max(m["slowest_s"], s["slowest_s"])
            for code, count in s["codes"].items():
                m["codes"][code] = m["codes"].get(code, 0) + count
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=100_000, help="cases per reader")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--readers", default=",".join(F.READER_KINDS))
    ap.add_argument("--max-seconds", type=float, default=None)
    ap.add_argument("--failures", type=Path, default=Path("fuzz-failures.jsonl"))
    ap.add_argument("--report", type=float, default=300.0, help="seconds between summaries")
    ap.add_argument("--jobs", type=int, default=1,
                    help="processes; each runs its share of every reader's cases from its own "
                         "seed [seed, job] (1: the single stream of --seed)")
    args = ap.parse_args(argv)
    kinds = [k for k in args.readers.split(",") if k]
    t0 = time.monotonic()
    if args.jobs <= 1:
        stats = run_slice(kinds, args.cases, args.seed, args.max_seconds, args.report,
                          args.failures)
    else:
        share = [args.cases // args.jobs + (w < args.cases % args.jobs) for w in range(args.jobs)]
        jobs = [(kinds, share[w], [args.seed, w], args.max_seconds, args.report, args.failures, w)
                for w in range(args.jobs)]
        with ProcessPoolExecutor(args.jobs) as pool:
            stats = merge(list(pool.map(_slice, jobs)))
    _print(stats, time.monotonic() - t0, final=True)
    return 1 if any(s["problems"] for s in stats.values()) else 0


def _print(stats: Stats, seconds: float, final: bool, worker: int | None = None) -> None:
    head: dict[str, Any] = {"final": final, "seconds": round(seconds, 1)}
    if worker is not None:
        head["job"] = worker
    print(json.dumps({**head, "readers": stats}), flush=True)


if __name__ == "__main__":
    sys.exit(main())
