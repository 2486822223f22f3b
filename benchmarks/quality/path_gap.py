"""Path / path bound per cell of a ``rearrange bench`` output directory, run on demand:
``python benchmarks/quality/path_gap.py OUT_DIR``.

The bench's plans are kept; their path bound is computed again, once as ``path_bound`` gives it
and once without the sequence bound's linear program (``bounds/sequence_lp.py``: the bound as it
was before it), so the two columns compare the same plans. Also: which bound gave the value
(events / sequence / assignment) and the median time of ``path_bound``.
"""

from __future__ import annotations

import argparse
import collections
import json
import statistics
import time
from pathlib import Path


def main() -> None:
    from rearrange.bounds import sequence_lp
    from rearrange.bounds.path import path_bound
    from rearrange.scene import Scene

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("out", type=Path, help="a `rearrange bench -o` directory")
    args = ap.parse_args()
    scenes = {}
    for line in (args.out / "scenes.jsonl").read_text().splitlines():
        row = json.loads(line)
        if row.get("scene"):
            scenes[row["key"]] = row["scene"]
    cells: dict[tuple[float, int], list[dict]] = collections.defaultdict(list)
    for line in (args.out / "results.jsonl").read_text().splitlines():
        row = json.loads(line)
        cell = row["meta"]["cell"]
        cells[(float(cell["density"]), int(cell["n"]))].append(row)
    print("| cell | solved | actions / action bound | path / path bound without the program "
          "| path / path bound | events / sequence / assignment | path_bound s (median) |")
    print("|---|---|---|---|---|---|---|")
    for (density, n), rows in sorted(cells.items()):
        solved = [r for r in rows if r["solved"]]
        if not solved:
            print(f"| D={density} n={n} | 0/{len(rows)} | - | - | - | - | - |")
            continue
        now, before, times = [], [], []
        methods: collections.Counter[str] = collections.Counter()
        for r in solved:
            scene = Scene.from_dict(scenes[r["meta"]["instance"]])
            t = time.perf_counter()
            pb = path_bound(scene, actions=r["actions"])
            times.append(time.perf_counter() - t)
            keep, sequence_lp.MAX_EVENTS = sequence_lp.MAX_EVENTS, -1
            try:
                old = path_bound(scene, actions=r["actions"])
            finally:
                sequence_lp.MAX_EVENTS = keep
            assert pb is not None and old is not None and pb.value >= old.value
            now.append(r["path_length"] / pb.value)
            before.append(r["path_length"] / old.value)
            methods[pb.method] += 1
        ratio = statistics.mean(r["actions_ratio"] for r in solved)
        print(f"| D={density} n={n} | {len(solved)}/{len(rows)} | {ratio:.3f} "
              f"| {statistics.mean(before):.3f} | {statistics.mean(now):.3f} "
              f"| {methods['events']} / {methods['sequence']} / {methods['assignment']} "
              f"| {statistics.median(times):.2f} |", flush=True)


if __name__ == "__main__":
    main()
