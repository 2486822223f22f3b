"""Large inputs: how long reading and checking an N-object scene takes (default 100,000 objects,
16 MB), split into the file checks (``rearrange.io.read_json``: size, encoding, depth, duplicate
keys, parsing), building the well-formed Scene (schema and placement checks) and writing it back
(``Scene.save``: what ``rearrange convert`` does after reading), and ``rearrange validate``'s path
for a plan of that scene with no action (``Plan.from_dict`` and ``validate``: it ends "not at its
goal"). Wall-clock seconds, and CPU seconds (``*_cpu_s``: the figure to compare on a shared
machine).

    python benchmarks/hostile_sizes.py --objects 100000
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from rearrange import Plan, validate
from rearrange.io import read_json
from rearrange.scene import Scene


def grid_scene(n: int) -> dict[str, object]:
    """``n`` unit squares on a grid, each goal 1.5 to the right of its start."""
    side = int(n**0.5) + 1
    objs = [{"id": k, "shape": {"type": "rectangle", "width": 1, "height": 1},
             "start": {"x": 3 * (k // side) + 1, "y": 3 * (k % side) + 1, "theta": 0},
             "goal": {"x": 3 * (k // side) + 2.5, "y": 3 * (k % side) + 1, "theta": 0}}
            for k in range(n)]
    size = 3 * side + 3
    return {"workspace": {"xmin": 0, "ymin": 0, "xmax": size, "ymax": size}, "objects": objs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=100_000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "big.json"
        f.write_text(json.dumps(grid_scene(args.objects)))
        t0, c0 = time.perf_counter(), time.process_time()
        data = read_json(f)
        t1, c1 = time.perf_counter(), time.process_time()
        scene = Scene.from_dict(data, str(f))
        t2, c2 = time.perf_counter(), time.process_time()
        scene.save(Path(tmp) / "out.json")
        t3, c3 = time.perf_counter(), time.process_time()
        plan = Plan.from_dict({"format": "rearrange-plan/1", "scene": data, "actions": []})
        t4, c4 = time.perf_counter(), time.process_time()
        validate(plan)
        t5, c5 = time.perf_counter(), time.process_time()
        print(json.dumps({"objects": scene.n, "file_mb": round(f.stat().st_size / 2**20, 1),
                          "read_json_s": round(t1 - t0, 2), "scene_s": round(t2 - t1, 2),
                          "save_s": round(t3 - t2, 2), "plan_s": round(t4 - t3, 2),
                          "validate_s": round(t5 - t4, 2), "read_json_cpu_s": round(c1 - c0, 2),
                          "scene_cpu_s": round(c2 - c1, 2), "save_cpu_s": round(c3 - c2, 2),
                          "plan_cpu_s": round(c4 - c3, 2), "validate_cpu_s": round(c5 - c4, 2),
                          "per_object_ms": round(1000 * (t2 - t1) / scene.n, 3)}))

if __name__ == "__main__":
    main()
