"""Fuzz every reader through the CLI in-process: N mutated inputs per reader (default 100,000).

Counts per reader: cases, exit codes, contract problems (traceback, exit code outside 0/1/2, more
than one stderr line, slower than 2 s, files written on failure) and the slowest case. Problems
are appended to ``--failures`` with the mutation steps that reproduce them
(``tests/fuzzing.py``: ``mutate(base_documents()[kind], steps)``). ``--max-seconds`` stops early;
the printed counts are the cases actually run.

    nice -n 19 python benchmarks/fuzz_readers.py --cases 100000 --failures fuzz-failures.jsonl
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import fuzzing as F


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=100_000, help="cases per reader")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--readers", default=",".join(F.READER_KINDS))
    ap.add_argument("--max-seconds", type=float, default=None)
    ap.add_argument("--failures", type=Path, default=Path("fuzz-failures.jsonl"))
    ap.add_argument("--report", type=float, default=300.0, help="seconds between summaries")
    args = ap.parse_args(argv)
    kinds = [k for k in args.readers.split(",") if k]
    base = F.base_documents()
    rng = np.random.default_rng(args.seed)
    stats = {k: {"cases": 0, "codes": {}, "problems": 0, "slowest_s": 0.0} for k in kinds}
    t0 = last = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "case"
        for i in range(args.cases * len(kinds)):
            if args.max_seconds is not None and time.monotonic() - t0 > args.max_seconds:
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
                with args.failures.open("a") as fh:
                    fh.write(json.dumps({"kind": kind, "steps": steps, "problem": r.problem})
                             + "\n")
            if time.monotonic() - last > args.report:
                last = time.monotonic()
                _print(stats, last - t0, final=False)
    _print(stats, time.monotonic() - t0, final=True)
    return 1 if any(s["problems"] for s in stats.values()) else 0


def _print(stats: dict[str, dict[str, object]], seconds: float, final: bool) -> None:
    print(json.dumps({"final": final, "seconds": round(seconds, 1), "readers": stats}), flush=True)


if __name__ == "__main__":
    sys.exit(main())
