"""Physics replay benchmark, run on demand: ``python benchmarks/bench_physics.py [--scenes N]``.

Needs the ``physics`` extra. Prints Markdown tables:

1. the paper's 12-action Table 4 plan on the bundled scene, SCARA, gantry and the tests'
   five-joint MJCF arm driven by differential IK (mink): wall time,
   simulated time and the real-time factor (target: under a minute of wall time);
2. every planner's plan on the bundled scene (seed 0, ``--time-limit`` seconds), replayed by the
   SCARA: success, max final error, max disturbance (scene units), wall time;
3. ``--scenes`` generated scenes (mixed shapes, ``--objects`` objects, density 0.3, 300 x 300 mm,
   seeds 0..N-1) planned by the default planner and replayed: the same columns and a summary;
4. the same scenes planned by every planner (seed 0, ``--time-limit``) and replayed by the SCARA:
   per planner, how many it solved and how many replayed ok, the largest final error and
   disturbance, median and largest wall time.

Every plan is checked with :func:`rearrange.validate` first. Wall time includes waiting for a
core on a shared machine; CPU time is shown next to it.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

from rearrange import Plan, Scene, example_scene, plan, validate
from rearrange.generate import generate
from rearrange.physics import simulate
from rearrange.planners import DEFAULT_PLANNER, PLANNERS

TABLE4 = Path(__file__).resolve().parents[1] / "tests" / "data" / "paper-table4-plan.json"
ARM5 = TABLE4.with_name("arm5.xml")


def _replay(p: Plan, robot: str = "scara", **kw: Any) -> tuple[Any, dict[str, Any], float]:
    assert validate(p).valid
    c0 = time.process_time()
    rep = simulate(p, robot=robot, **kw)
    return rep, rep.to_dict(), time.process_time() - c0


def _replay_row(label: str, p: Plan, robot: str = "scara", **kw: Any
                ) -> tuple[str, bool, float, float]:
    rep, d, cpu = _replay(p, robot, **kw)
    status = "ok" if rep.ok else f"**{rep.failure}**"
    print(f"| {label} | {len(p.actions)} | {status} | {d['max_final_error']:.3f} | "
          f"{d['max_disturbance']['value']:.4f} | {rep.sim_time_s:.1f} | {rep.wall_time_s:.1f} | "
          f"{cpu:.1f} | {rep.real_time_factor:.1f} |")
    return label, rep.ok, d["max_final_error"], rep.wall_time_s


HEADER = ("| plan | actions | replay | max final error | max disturbance | sim s | wall s | "
          "CPU s | real-time factor |\n|---|---|---|---|---|---|---|---|---|")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--objects", type=int, default=6)
    ap.add_argument("--time-limit", type=float, default=5.0)
    args = ap.parse_args()

    print("## 12-action plan (paper's Table 4)\n")
    print(HEADER)
    t4 = Plan.load(TABLE4)
    for robot in ("scara", "gantry"):
        _replay_row(f"table 4, {robot}", t4, robot)
    _replay_row("table 4, arm5.xml (mink)", t4, str(ARM5), site="tcp")

    print("\n## Every planner on the bundled scene (SCARA)\n")
    print(HEADER)
    sc = example_scene()
    for name in PLANNERS:
        res = plan(sc, planner=name, seed=0, time_limit=args.time_limit)
        if res.plan is None:
            print(f"| {name} | - | no plan ({res.status.value}) | | | | | | |")
            continue
        _replay_row(name, res.plan)

    print(f"\n## {args.scenes} generated scenes ({DEFAULT_PLANNER}, SCARA)\n")
    print(HEADER)
    rows = []
    scenes: list[Scene] = [
        generate(args.objects, 0.3, shape="mixed", seed=seed, width=300.0, height=300.0)
        .replace(units="mm") for seed in range(args.scenes)]
    for seed, g in enumerate(scenes):
        res = plan(g, seed=0, time_limit=args.time_limit)
        assert res.plan is not None, res.message
        rows.append(_replay_row(f"mixed seed {seed}", res.plan))
    ok = sum(r[1] for r in rows)
    print(f"\n{ok}/{len(rows)} replayed ok; max final error {max(r[2] for r in rows):.3f} mm; "
          f"wall time median {statistics.median(r[3] for r in rows):.1f} s, "
          f"max {max(r[3] for r in rows):.1f} s")

    print(f"\n## Every planner on the {args.scenes} generated scenes (SCARA)\n")
    print("| planner | solved | replayed ok | actions | max final error | max disturbance | "
          "wall s median | wall s max | first failure |\n|---|---|---|---|---|---|---|---|---|")
    for name in PLANNERS:
        solved, good, acts = 0, 0, 0
        errs: list[float] = []
        dists: list[float] = []
        walls: list[float] = []
        first = ""
        for seed, g in enumerate(scenes):
            res = plan(g, planner=name, seed=0, time_limit=args.time_limit)
            if res.plan is None:
                continue
            solved += 1
            acts += len(res.plan.actions)
            rep, d, _ = _replay(res.plan)
            good += rep.ok
            if not rep.ok and not first:
                first = f"seed {seed}: {rep.failure}"
            errs.append(d["max_final_error"])
            dists.append(d["max_disturbance"]["value"])
            walls.append(rep.wall_time_s)
        figs = (f"{max(errs):.3f} | {max(dists):.4f} | {statistics.median(walls):.1f} | "
                f"{max(walls):.1f}" if walls else "- | - | - | -")
        print(f"| {name} | {solved}/{len(scenes)} | {good}/{solved} | {acts} | {figs} | "
              f"{first or '-'} |", flush=True)


if __name__ == "__main__":
    main()
