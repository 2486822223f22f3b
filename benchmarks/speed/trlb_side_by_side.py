"""TRLB's own code and the dependency planner side by side on TRLB's arrangement files, run on
demand (TRLB is not installed in CI): ``python benchmarks/speed/trlb_side_by_side.py
--trlb-src DIR [--arrangements DIR] [--cells 0.3:10,0.5:7,...] [--per-cell K] [--time-limit T]
[--variants BST,OS] [--trlb-timeout S] [--path-bound assignment|full|none] [--json FILE]``.

``DIR`` is a checkout of github.com/arc-l/TRLB (docs/benchmarks.md, "Side by side with TRLB's
own code", says which commit and how to install what it needs). TRLB runs as a user would run
it: its ``planner.TRLB_components_selector`` called in a separate process with ``sys.path`` at
``DIR/disk_experiments`` (nothing of it is copied here; one run-time shim, ``numpy.Inf``, which
numpy 2 removed). Instance ``k`` of a cell is arrangement ``k`` -> ``k + 1`` (mod the folder's
count), as the ``trlb:DIR`` suite pairs them; both planners see the scene of
``rearrange.experiments.suites._trlb_pair``: workspace [0, W] x [0, H], the file's radius.

Per instance: TRLB (RBM-SP-BST, the ICRA 2022 paper's best, and its one-shot ``OS`` variant)
timed inside its process around the planner call alone (wall and CPU), its ``action_list``
(``(object index, from (x, y), to (x, y))``) turned into a ``rearrange-plan/1`` plan and checked
by ``rearrange.validate``; the dependency planner's first plan of the anytime stream
(``on_plan``, as ``first_plan.py``) and its plan at ``--time-limit``; actions and tool path by
``rearrange.metrics``, against the action bound and a path bound for each plan's action count.
One instance at a time, one core (BLAS threads pinned to 1).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
os.environ.setdefault("MPLBACKEND", "Agg")

DEFAULT_CELLS = "0.3:10,0.3:20,0.3:40,0.4:10,0.4:20,0.4:40,0.5:7,0.5:10,0.5:20,0.5:40"
HIGH_LEVEL = {"BST": "BST", "OS": "OS"}


# ---- TRLB, in its own process ------------------------------------------------------------------
def _trlb_server(conn: Any, src: str) -> None:
    """Import TRLB from ``src`` and answer ``(variant, start, goal, H, W, r, seed)`` requests
    with ``(action_list, wall s, CPU s, error)`` until ``None``."""
    import contextlib
    import io
    import random
    import traceback

    import numpy

    if not hasattr(numpy, "Inf"):  # TRLB's tools/util.py imports numpy.Inf (removed in numpy 2)
        numpy.Inf = numpy.inf  # type: ignore[attr-defined]
    sys.path.insert(0, str(Path(src) / "disk_experiments"))
    with contextlib.redirect_stdout(io.StringIO()):
        import planner  # TRLB's planner.py
    conn.send("ready")
    while True:
        req = conn.recv()
        if req is None:
            return
        variant, start, goal, height, width, radius, seed = req
        random.seed(seed)
        numpy.random.seed(seed)
        err = ""
        actions: list[Any] = []
        out = io.StringIO()
        c0, w0 = time.process_time(), time.perf_counter()
        try:
            with contextlib.redirect_stdout(out):
                p = planner.TRLB_components_selector(
                    start, goal, height, width, radius, high_level=HIGH_LEVEL[variant],
                    primitive_plan="RBM", buffer_generation="SP", robust_sampling=False,
                    PP=False)
            actions = [(int(a[0]), tuple(map(float, a[1][:2])), tuple(map(float, a[2][:2])))
                       for a in p.action_list]
        except Exception:  # TRLB's own failure: reported, not fatal
            err = traceback.format_exc(limit=2).strip().splitlines()[-1]
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        conn.send((actions, wall, cpu, err))


class Trlb:
    """A TRLB server process; restarted after a run that outlives its timeout."""

    def __init__(self, src: str) -> None:
        import multiprocessing as mp

        self.src = src
        self.ctx = mp.get_context("spawn")
        # TRLB's search iterates over sets of strings: a fixed hash seed makes its runs repeat.
        os.environ["PYTHONHASHSEED"] = "0"
        self._start()

    def _start(self) -> None:
        self.conn, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=_trlb_server, args=(child, self.src), daemon=True)
        self.proc.start()
        if not self.conn.poll(120):
            raise SystemExit("TRLB did not start within 120 s")
        try:
            msg = self.conn.recv()
        except EOFError:
            raise SystemExit(f"TRLB at {self.src} could not be imported (see the error above)"
                             ) from None
        assert msg == "ready"

    def run(self, req: tuple[Any, ...], timeout: float) -> tuple[list[Any], float, float, str]:
        self.conn.send(req)
        if self.conn.poll(timeout):
            try:
                return self.conn.recv()  # type: ignore[no-any-return]
            except EOFError:
                err = "TRLB's process died"
        else:
            err = f"no plan in {timeout:g} s (stopped)"
        self.proc.kill()
        self.proc.join()
        self._start()
        return [], timeout, float("nan"), err

    def close(self) -> None:
        self.conn.send(None)
        self.proc.join(5)


# ---- one instance ------------------------------------------------------------------------------
@dataclass
class Run:
    """One planner's answer on one instance."""

    solved: bool = False  # a plan that our validator accepts
    returned: bool = False  # a plan at all
    wall: float = float("nan")
    cpu: float = float("nan")
    actions: int = 0
    path: float = float("nan")
    path_bound: float | None = None
    reason: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {k: None if isinstance(v, float) and v != v else v
                for k, v in self.__dict__.items()}


@dataclass
class Record:
    density: float
    n: int
    k: int
    name: str
    action_bound: int = 0
    direct: float = 0.0
    runs: dict[str, Run] = field(default_factory=dict)


def _bound(scene: Any, actions: int, how: str) -> float | None:
    if how == "none":
        return None
    if how == "full":
        from rearrange.bounds.path import path_bound

        pb = path_bound(scene, actions=actions)
        return None if pb is None else pb.value
    from rearrange.bounds.path import assignment_bound

    return assignment_bound(scene, actions)


def _measure(scene: Any, plan: Any, run: Run, how: str) -> None:
    from rearrange import validate
    from rearrange.metrics import plan_metrics

    run.returned = True
    v = validate(plan)
    run.solved = v.valid
    run.reason = v.reason
    m = plan_metrics(plan)
    run.actions, run.path = m.actions, m.path_length
    run.path_bound = _bound(scene, m.actions, how)


def trlb_plan(scene: Any, action_list: list[Any]) -> Any:
    """TRLB's ``action_list`` as a plan on ``scene``: object index ``i`` is point ``i`` of both
    files (our object ``i``), poses are centres (x, y) in the same frame, discs have no angle."""
    from rearrange import Plan
    from rearrange.plans import Action

    acts = [Action(object=scene.objects[i].id, pick={"x": p[0], "y": p[1], "theta": 0.0},
                   place={"x": q[0], "y": q[1], "theta": 0.0}) for i, p, q in action_list]
    return Plan(planner="TRLB", scene=scene, actions=tuple(acts))


def run_instance(trlb: Trlb, rec: Record, start: Path, goal: Path, args: argparse.Namespace
                 ) -> None:
    import json

    from rearrange import Plan, plan
    from rearrange.bounds import lower_bounds
    from rearrange.experiments.suites import _trlb_pair

    scene = _trlb_pair(str(start), str(goal), rec.name)
    b = lower_bounds(scene)
    rec.action_bound, rec.direct = b.action_bound, b.direct_path
    s, g = json.loads(start.read_text()), json.loads(goal.read_text())
    st = {i: tuple(p) for i, p in enumerate(s["point_list"])}
    go = {i: tuple(p) for i, p in enumerate(g["point_list"])}
    for variant in args.variants:
        req = (variant, st, go, s["Workspace_Height"], s["Workspace_Width"], s["Object_Radius"],
               args.seed)
        actions, wall, cpu, err = trlb.run(req, args.trlb_timeout)
        run = Run(wall=wall, cpu=cpu, reason=err)
        if actions:
            _measure(scene, trlb_plan(scene, actions), run, args.path_bound)
        elif not err:
            run.reason = "no plan (empty action_list)"
        rec.runs[f"TRLB-{variant}"] = run
    firsts: list[tuple[Plan, float]] = []
    c0 = time.process_time()

    def hear(p: Plan) -> None:
        if not firsts:
            firsts.append((p, time.process_time() - c0))

    res = plan(scene, "dependency", seed=args.seed, time_limit=args.time_limit, on_plan=hear)
    first = Run()
    if firsts:
        p, cpu = firsts[0]
        first.wall, first.cpu = float(p.planning_time_s or 0.0), cpu
        _measure(scene, p, first, args.path_bound)
    rec.runs["ours-first"] = first
    final = Run(wall=float(res.plan.planning_time_s or 0.0) if res.plan else float("nan"))
    if res.plan is not None:
        _measure(scene, res.plan, final, args.path_bound)
    else:
        final.reason = f"{res.status}"
    rec.runs["ours-final"] = final


# ---- tables ------------------------------------------------------------------------------------
def _ms(xs: list[float]) -> str:
    xs = [x for x in xs if x == x]
    if not xs:
        return "-"
    return f"{1000 * statistics.median(xs):.0f} / {1000 * max(xs):.0f}"


def _mean(xs: list[float], fmt: str = "{:.1f}") -> str:
    xs = [x for x in xs if x == x]
    return fmt.format(statistics.mean(xs)) if xs else "-"


def tables(records: list[Record], args: argparse.Namespace) -> str:
    cells: dict[tuple[float, int], list[Record]] = {}
    for r in records:
        cells.setdefault((r.density, r.n), []).append(r)
    names = [f"TRLB-{v}" for v in args.variants]
    t = args.time_limit
    out = [f"Times: median / max ms, wall (CPU median). Ours: the dependency planner's first plan "
           f"of the anytime stream; its plan at {t:g} s for quality.", ""]
    head = ["D", "n", "instances"]
    head += [f"solved {x}" for x in names] + [f"solved ours (first / {t:g} s)"]
    head += [f"{x} time" for x in names] + ["ours first-plan time"]
    out += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (d, n), rs in sorted(cells.items()):
        row = [f"{d:g}", str(n), str(len(rs))]
        for x in names:
            row.append(f"{sum(r.runs[x].solved for r in rs)}")
        row.append(f"{sum(r.runs['ours-first'].solved for r in rs)} / "
                   f"{sum(r.runs['ours-final'].solved for r in rs)}")
        for x in [*names, "ours-first"]:
            ok = [r.runs[x] for r in rs if r.runs[x].returned]
            cpu = [u.cpu for u in ok if u.cpu == u.cpu]
            c = f" ({1000 * statistics.median(cpu):.0f})" if cpu else ""
            row.append(_ms([u.wall for u in ok]) + c)
        out.append("| " + " | ".join(row) + " |")
    out += ["", "Quality, means over the instances that TRLB-BST and both of ours solved (valid "
            "under our validator; OS: over those of them it solved, count in brackets): actions "
            "(and the action bound), tool path / path bound (the bound for each plan's own "
            f"action count, {args.path_bound}).", ""]
    cols = [*names, "ours-first", "ours-final"]
    core = [x for x in cols if x != "TRLB-OS"]
    label = {**{x: x for x in names}, "ours-first": "ours first", "ours-final": f"ours {t:g} s"}
    head = ["D", "n", "common", "action bound"] + [f"actions {label[x]}" for x in cols]
    head += [f"path / bound {label[x]}" for x in cols]
    out += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (d, n), rs in sorted(cells.items()):
        common = [r for r in rs if all(r.runs[x].solved for x in core)]
        row = [f"{d:g}", str(n), str(len(common)), _mean([r.action_bound for r in common])]
        acts, paths = [], []
        for x in cols:
            sub = [r for r in common if r.runs[x].solved]
            tag = f" ({len(sub)})" if len(sub) < len(common) else ""
            acts.append(_mean([r.runs[x].actions for r in sub]) + tag)
            paths.append(_mean([r.runs[x].path / r.runs[x].path_bound for r in sub
                                if r.runs[x].path_bound], "{:.3f}") + tag)
        out.append("| " + " | ".join(row + acts + paths) + " |")
    bad = [(r, x) for r in records for x in names if r.runs[x].returned and not r.runs[x].solved]
    out += ["", f"TRLB plans our validator refuses: {len(bad)} of "
            f"{sum(r.runs[x].returned for r in records for x in names)}"]
    out += [f"- {r.name} {x}: {r.runs[x].reason}" for r, x in bad]
    fails = [(r, x) for r in records for x in names if not r.runs[x].returned]
    out += [f"- {r.name} {x}: no plan: {r.runs[x].reason}" for r, x in fails]
    return "\n".join(out)


def save(path: str, records: list[Record]) -> None:
    from rearrange.io import write_json

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_json(path, [{"density": r.density, "n": r.n, "k": r.k, "name": r.name,
                       "action_bound": r.action_bound, "direct_path": r.direct,
                       "runs": {x: u.as_dict() for x, u in r.runs.items()}} for r in records])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trlb-src", required=True, help="a checkout of github.com/arc-l/TRLB")
    ap.add_argument("--arrangements", help="default: TRLB-SRC/disk_experiments/arrangements")
    ap.add_argument("--cells", default=DEFAULT_CELLS, help="density:n pairs, comma-separated")
    ap.add_argument("--per-cell", type=int, default=10)
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--variants", default="BST,OS", help="TRLB high-level planners: BST, OS")
    ap.add_argument("--trlb-timeout", type=float, default=30.0)
    ap.add_argument("--path-bound", choices=("assignment", "full", "none"), default="assignment")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="write every instance's figures here")
    ap.add_argument("--tables-from", help="print the tables of a --json file and stop")
    args = ap.parse_args()
    args.variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    if not set(args.variants) <= set(HIGH_LEVEL):
        ap.error(f"--variants: choose from {', '.join(HIGH_LEVEL)}")
    if args.tables_from:
        from rearrange.io import read_json

        print(tables([Record(r["density"], r["n"], r["k"], r["name"], r["action_bound"],
                             r["direct_path"], {x: Run(**{k: float("nan") if v is None else v
                                                         for k, v in u.items()})
                                                for x, u in r["runs"].items()})
                      for r in read_json(args.tables_from)], args))
        return
    src = Path(args.trlb_src)
    if not (src / "disk_experiments" / "planner.py").is_file():
        ap.error(f"--trlb-src: no disk_experiments/planner.py in {src}")
    arr = Path(args.arrangements) if args.arrangements else src / "disk_experiments/arrangements"
    trlb = Trlb(str(src))
    records: list[Record] = []
    # A first plan() loads what the planners import lazily: kept out of the first instance's CPU.
    from rearrange import plan
    from rearrange.examples import example_scene

    plan(example_scene(), "dependency", seed=args.seed, time_limit=0.5)
    try:
        for cell in args.cells.split(","):
            ds, ns = cell.split(":")
            d, n = float(ds), int(ns)
            folder = arr / f"D={d:g}" / f"n={n}"
            files = sorted(folder.glob("*.json"), key=lambda f: int(f.name.split("_")[0]))
            if len(files) < 2:
                print(f"skipped D={d:g} n={n}: fewer than two files in {folder}", file=sys.stderr)
                continue
            for k in range(min(args.per_cell, len(files))):
                f, g = files[k], files[(k + 1) % len(files)]
                rec = Record(d, n, k, f"D={d:g}/n={n}/{f.stem}-to-{g.stem}")
                run_instance(trlb, rec, f, g, args)
                records.append(rec)
                if args.json:  # after every instance: a long run stopped early keeps its part
                    save(args.json, records)
                print(rec.name, {x: (u.solved, round(u.wall, 4), u.actions)
                                 for x, u in rec.runs.items()}, file=sys.stderr, flush=True)
    finally:
        trlb.close()
    print(tables(records, args))


if __name__ == "__main__":
    main()
