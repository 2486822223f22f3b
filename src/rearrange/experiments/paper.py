"""The paper's experiments (sections 2.3 and 3; Figs. 4-9, Table 4) behind ``rearrange experiment``.

:data:`EXPERIMENTS` is the registry; each experiment writes figures, CSV data and
``summary.md`` into one folder through the runner (parallel, resumable) and is deterministic for
a seed. What each one does and how: ``docs/experiments.md``.
"""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rearrange.bounds import lower_bounds
from rearrange.errors import InputError
from rearrange.experiments.runner import Task, run_task, run_tasks
from rearrange.io import write_text
from rearrange.metrics import plan_metrics
from rearrange.plans import Plan
from rearrange.scene import Scene
from rearrange.validation import validate

#: GA iterations when not given (section 3: "set to stop after 300 iterations").
GA_ITERATIONS = 300
#: The P(c) and P(m) values of the sweep (section 3: steps of 0.1 in [0, 1]).
PROBABILITIES = tuple(round(0.1 * i, 1) for i in range(11))
#: The crossover probability of Fig. 6.
FIG6_CROSSOVER = 0.1
#: Solutions drawn in Fig. 4 (the paper shows ten of the thirty).
FIG4_SOLUTIONS = 10
#: Time limit of the extra planners in ``compare`` (the CLI's ``plan`` default).
COMPARE_TIME_LIMIT = 10.0
#: Planners of Fig. 9, in the order of the figure; the project's strongest ones are appended.
FIG9_PLANNERS = ("constructive", "ga", "greedy")
#: Further planners ``compare`` reports against greedy when they are registered.
STRONG_PLANNERS = ("dependency", "exact")
#: Field names of the GA's crossover and mutation probabilities (rearrange.planners.ga.Params).
GA_CROSSOVER = "crossover"
GA_MUTATION = "mutation"
#: Name of the summary file in every output folder.
SUMMARY = "summary.md"
#: Columns of a Table 4-style instruction table.
INSTRUCTION_COLUMNS = ("t", "ID", "x1", "y1", "theta1", "x2", "y2", "theta2")


# ---- small helpers ----------------------------------------------------------------------------
def _example() -> Scene:
    from rearrange.examples import example_scene

    return example_scene()


def _fmt(x: Any, digits: int = 2) -> str:
    """A number for Markdown: fixed digits, integers as integers, missing values as a dash."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]], digits: int = 2) -> str:
    """A GitHub-flavoured Markdown table; numbers with ``digits`` decimals."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(v, digits) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def write_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    """A CSV file, written atomically; None becomes an empty field, floats keep full precision."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in rows:
        w.writerow(["" if v is None else v for v in row])
    write_text(path, buf.getvalue())


def _save(fig_or_ax: Any, path: Path) -> None:
    # Imported here: matplotlib loads only when an experiment draws, not on import of this module.
    from rearrange.plotting import save

    save(fig_or_ax, path)


def instructions(plan: Plan) -> list[tuple[Any, ...]]:
    """The plan as the paper's Table 4: ``(t, ID, x1, y1, theta1, x2, y2, theta2)`` per action.

    ``t`` counts from 1; ``(x1, y1, theta1)`` is the pick pose and ``(x2, y2, theta2)`` the place
    pose (goal or buffer), in scene units and degrees.
    """
    return [(t, a.object, a.pick.x, a.pick.y, a.pick.theta, a.place.x, a.place.y, a.place.theta)
            for t, a in enumerate(plan.actions, start=1)]


def _instruction_markdown(plan: Plan) -> str:
    rows = [(*row, to) for row, to in zip(instructions(plan), plan.targets(), strict=True)]
    return markdown_table([*INSTRUCTION_COLUMNS, "to"], rows, digits=1)


def _bounds(scene: Scene) -> dict[str, Any]:
    """The scene's lower bounds, computed once and shared by every task on it."""
    b = lower_bounds(scene)
    return {"direct_path": b.direct_path, "action_bound": b.action_bound,
            "fvs_optimal": b.fvs.optimal}


def _without_population(task: Task) -> dict[str, Any]:
    """:func:`run_task` minus the constructive population (30 plans with their scenes per record),
    which only the ``constructive`` experiment reads."""
    rec = run_task(task)
    info = rec.get("info")
    if isinstance(info, dict):
        info.pop("population", None)
    return rec


def _ga_params(crossover: float | None = None, mutation: float | None = None,
               iterations: int | None = None) -> dict[str, Any]:
    """GA parameters for a Task (the ones given; the GA's defaults for the rest). An unknown
    field name is an error when the task runs, never dropped silently."""
    given = ((GA_CROSSOVER, crossover), (GA_MUTATION, mutation), ("iterations", iterations))
    return {name: value for name, value in given if value is not None}


@dataclass(frozen=True)
class _Run:
    """What an experiment needs to run tasks: where, how parallel, whether to show progress."""

    out: Path
    workers: int
    scheduler: str | None
    progress: bool

    def tasks(self, tasks: Sequence[Task], label: str,
              fn: Callable[[Task], dict[str, Any]] = _without_population) -> list[dict[str, Any]]:
        return run_tasks(tasks, self.out, workers=self.workers, scheduler=self.scheduler,
                         progress=self.progress, fn=fn, label=label)


def _planner_time(records: Sequence[dict[str, Any]]) -> float:
    return float(sum(r.get("time_s") or 0.0 for r in records))


def _timing(records: Sequence[dict[str, Any]], wall: float, workers: int) -> list[str]:
    runs = len(records)
    cpu = _planner_time(records)
    return [
        "## Time",
        "",
        f"- planner runs: {runs}, planner time {cpu:.1f} s in total "
        f"({cpu / max(runs, 1):.3f} s per run)",
        f"- this invocation: {wall:.1f} s wall clock with {workers} worker(s) "
        "(runs already in results.jsonl are not repeated)",
    ]


def _files(out: Path, names: Sequence[str]) -> list[str]:
    return ["## Files", "", *[f"- `{n}`" for n in names if (out / n).exists()]]


# ---- constructive: Figs. 4, 5 and Table 4 -----------------------------------------------------
def _trace(stats: Sequence[dict[str, float]], k: int) -> list[float]:
    """Phi12 of solution ``k`` per iteration, up to and including the iteration it finishes."""
    out: list[float] = []
    for row in stats:
        v = row.get(f"phi_{k}")
        if v is None:
            break
        out.append(float(v))
        if v == 0.0:
            break
    return out


def constructive(
    out: Path, runs: int = 1, iterations: int | None = None, seed: int = 0, workers: int = 1,
    scheduler: str | None = None, progress: bool = True,
) -> Path:
    """Section 2.3: the constructive heuristic's solution set on the bundled example.

    ``runs`` independent runs with seeds ``seed, seed + 1, ...``; ``iterations`` caps each run's
    iterations (default: the planner's own cap; the example finishes in well under a hundred).
    Figures come from the first run, as in the paper: Fig. 4 (Phi12, Eq. 3, of the first ten
    solutions per iteration; a trace ends where its solution reaches the goal), Fig. 5 (total tool
    path of every finished solution, in solution order; the best bar is dark) and a Table 4-style
    instruction table of the run's returned plan (its shortest solution: the paper's Table 4 shows
    one solution without saying which). The step-count spread (paper: 11-18) is reported per run
    and over all runs. Every population plan is checked by :func:`rearrange.validate`.
    """
    from rearrange.plotting import charts

    t0 = time.perf_counter()
    scene = _example()
    bounds = _bounds(scene)
    tasks = [Task(key=f"constructive/seed={seed + r}/iterations={iterations}",
                  scene=scene.to_dict(), planner="constructive", seed=seed + r, time_limit=None,
                  iterations=iterations, meta={"run": r}, bounds=bounds, keep_plan=True)
             for r in range(runs)]
    run = _Run(out, workers, scheduler, progress)
    records = run.tasks(tasks, "constructive", fn=run_task)

    per_run = []
    populations: list[list[Plan]] = []
    for rec in records:
        pop = [Plan.model_validate(p) for p in (rec.get("info") or {}).get("population", [])]
        populations.append(pop)
        steps = [len(p.actions) for p in pop]
        per_run.append((rec["seed"], rec["solved"], rec["iterations_done"], len(pop),
                        min(steps, default=None), max(steps, default=None),
                        rec["path_length"], rec["time_s"]))
    write_csv(out / "runs.csv", ("seed", "solved", "iterations", "finished", "min_steps",
                                 "max_steps", "best_path", "time_s"), per_run)

    first, pop = records[0], populations[0]
    stats = first.get("stats") or []
    solutions = sum(k.startswith("phi_") for k in stats[0]) if stats else 0
    traces = {f"A{k + 1}": _trace(stats, k) for k in range(min(FIG4_SOLUTIONS, solutions))}
    width = max((len(v) for v in traces.values()), default=0)
    write_csv(out / "fig4.csv", ("iteration", *traces),
              [(i + 1, *[v[i] if i < len(v) else None for v in traces.values()])
               for i in range(width)])
    _save(charts.solution_traces(traces, title="Fig. 4: fitness \u03a6\u2081,\u2082 of ten "
                                 "constructive solutions"), out / "fig4.png")

    checks = [validate(p) for p in pop]
    valid_all = sum(validate(p).valid for pl in populations[1:] for p in pl) + sum(
        c.valid for c in checks)
    rows5 = [(f"A{i + 1}", len(p.actions), c.metrics.buffer_moves, c.metrics.path_length,
              c.valid) for i, (p, c) in enumerate(zip(pop, checks, strict=True))]
    write_csv(out / "fig5.csv", ("solution", "steps", "buffer_moves", "path_length", "valid"),
              rows5)
    _save(charts.bars({r[0]: r[3] for r in rows5},
                      title="Fig. 5: total travelled path of the solution set"),
          out / "fig5.png")

    lines = ["# Constructive heuristic (paper, section 2.3; Figs. 4-5, Table 4)", "",
             f"Bundled example ({scene.n} objects), {runs} run(s), seeds {seed}.."
             f"{seed + runs - 1}, iteration cap "
             f"{'planner default' if iterations is None else iterations}.", ""]
    all_steps = [len(p.actions) for pl in populations for p in pl]
    if all_steps:
        lines += [f"- step count of the finished solutions: {min(all_steps)}-{max(all_steps)} "
                  f"(median {float(np.median(all_steps)):g}; paper: 11-18) over "
                  f"{len(all_steps)} solutions",
                  f"- population plans valid (rearrange.validate): {valid_all}/{len(all_steps)}",
                  f"- distinct plans in the first run's set: {len({p.actions for p in pop})} of "
                  f"{len(pop)} (the heuristic's clone step copies good solutions)"]
    if pop:
        paths = [r[3] for r in rows5]
        lines += [f"- total path of the first run's set: {min(paths):.1f}-{max(paths):.1f} "
                  f"(mean {float(np.mean(paths)):.1f}), direct-path bound "
                  f"{bounds['direct_path']:.1f}"]
    lines += ["", markdown_table(("seed", "solved", "iterations", "finished", "min steps",
                                  "max steps", "best path", "time s"), per_run), ""]
    if first["solved"]:
        best = Plan.from_dict(first["plan"])
        write_csv(out / "table4.csv", INSTRUCTION_COLUMNS, instructions(best))
        m = plan_metrics(best)
        lines += ["## Table 4: instructions of the first run's plan", "",
                  f"{m.actions} steps ({m.buffer_moves} to buffers), total path "
                  f"{m.path_length:.2f}; pick pose (x1, y1, theta1) at step t, place pose "
                  "(x2, y2, theta2) after it.", "", _instruction_markdown(best), ""]
    else:
        lines += [f"The first run found no plan: {first.get('message') or first.get('error')}",
                  ""]
    lines += [*_timing(records, time.perf_counter() - t0, workers), "",
              *_files(out, ("fig4.png", "fig4.csv", "fig5.png", "fig5.csv", "table4.csv",
                            "runs.csv", "results.jsonl"))]
    return _summary(out, lines)


# ---- convergence: Figs. 6 and 7 ---------------------------------------------------------------
def _best_curve(stats: Sequence[dict[str, float]], length: int) -> NDArray[np.float64]:
    """The run's best fitness per iteration, carried forward past its last iteration."""
    y = np.full(length, np.nan)
    vals = [float(s["best"]) if s.get("best") is not None else np.nan for s in stats][:length]
    y[: len(vals)] = vals
    if len(vals) and len(vals) < length:
        y[len(vals):] = vals[-1]
    return y


def _column_mean(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Mean of each column over its finite entries (NaN where there is none)."""
    ok = np.isfinite(a)
    n = ok.sum(axis=0)
    total = np.where(ok, a, 0.0).sum(axis=0)
    return np.where(n > 0, total / np.maximum(n, 1), np.nan)


def convergence(
    out: Path, runs: int = 10, iterations: int = GA_ITERATIONS, seed: int = 0, workers: int = 1,
    scheduler: str | None = None, progress: bool = True,
    grid: Sequence[float] = PROBABILITIES, fig6_crossover: float = FIG6_CROSSOVER,
) -> Path:
    """Section 3: GA convergence over the P(c) x P(m) grid (Figs. 6 and 7).

    Every cell of ``grid`` x ``grid`` gets ``runs`` GA runs of ``iterations`` iterations on the
    bundled example (seeds ``seed .. seed + runs - 1``, the same in every cell). Fig. 6: for the
    P(c) in ``grid`` nearest ``fig6_crossover`` (the paper's 0.1), the best fitness per iteration
    averaged over the runs, one curve per P(m). Fig. 7: the mean final fitness per cell, where the
    final fitness is the total tool path of the run's plan as recomputed by the validator (the
    GA's fitness, section 2.4); a run without a valid plan counts as missing.
    """
    from rearrange.plotting import charts

    t0 = time.perf_counter()
    scene = _example()
    bounds = _bounds(scene)
    sd = scene.to_dict()
    grid = [float(g) for g in grid]
    tasks = [Task(key=f"ga/pc={pc:g}/pm={pm:g}/seed={seed + r}/iterations={iterations}",
                  scene=sd, planner="ga", seed=seed + r, time_limit=None, iterations=iterations,
                  params=_ga_params(pc, pm, iterations), meta={"pc": pc, "pm": pm, "run": r},
                  bounds=bounds, keep_plan=True)
             for pc in grid for pm in grid for r in range(runs)]
    records = _Run(out, workers, scheduler, progress).tasks(tasks, "convergence")

    cell: dict[tuple[float, float], list[dict[str, Any]]] = {}
    for rec in records:
        cell.setdefault((rec["meta"]["pc"], rec["meta"]["pm"]), []).append(rec)
    write_csv(out / "runs.csv", ("pc", "pm", "seed", "solved", "path_length", "actions",
                                 "buffer_moves", "iterations", "time_s"),
              [(r["meta"]["pc"], r["meta"]["pm"], r["seed"], r["solved"], r["path_length"],
                r["actions"], r["buffer_moves"], r["iterations_done"], r["time_s"])
               for r in records])

    mean = np.full((len(grid), len(grid)), np.nan)
    rows7 = []
    for i, pc in enumerate(grid):
        for j, pm in enumerate(grid):
            recs = cell[(pc, pm)]
            paths = np.array([r["path_length"] for r in recs if r["solved"]], dtype=float)
            if paths.size:
                mean[i, j] = paths.mean()
            rows7.append((pc, pm, len(recs), int(paths.size),
                          float(paths.mean()) if paths.size else None,
                          float(paths.std()) if paths.size else None,
                          float(paths.min()) if paths.size else None))
    write_csv(out / "fig7.csv", ("pc", "pm", "runs", "solved", "mean_path", "std_path",
                                 "min_path"), rows7)
    _save(charts.heatmap(mean, grid, grid, title=f"Fig. 7: mean final fitness, {runs} run(s) "
                         "per cell", xlabel="P(m)", ylabel="P(c)", cbar_label="total path"),
          out / "fig7.png")

    pc6 = min(grid, key=lambda g: (abs(g - fig6_crossover), g))
    # The GA records its initial population as the first entry, so a curve has iterations + 1
    # points; the chart and fig6.csv count them from 1, as the paper's Fig. 4 does.
    length = max((len(r.get("stats") or []) for pm in grid for r in cell[(pc6, pm)]), default=0)
    curves: dict[str, list[float]] = {}
    for pm in grid:
        ys = np.array([_best_curve(r.get("stats") or [], length) for r in cell[(pc6, pm)]])
        curves[f"P(m)={pm:g}"] = _column_mean(ys.reshape(-1, length)).tolist()
    write_csv(out / "fig6.csv", ("iteration", *curves),
              [(t + 1, *[None if math.isnan(c[t]) else c[t] for c in curves.values()])
               for t in range(length)])
    _save(charts.convergence(curves, ylabel="best fitness (total path)",
                             title=f"Fig. 6: GA convergence, P(c) = {pc6:g}, mean of {runs} "
                             "run(s)"),
          out / "fig6.png")

    lines = ["# GA convergence over P(c) and P(m) (paper, section 3; Figs. 6-7)", "",
             f"Bundled example, {len(grid)} x {len(grid)} grid of P(c), P(m) "
             f"({', '.join(f'{g:g}' for g in grid)}), {runs} run(s) per cell (seeds {seed}.."
             f"{seed + runs - 1}), {iterations} iterations: {len(records)} GA runs.", ""]
    solved = [r for r in records if r["solved"]]
    lines.append(f"- runs with a valid plan: {len(solved)}/{len(records)}")
    if np.isfinite(mean).any():
        bi, bj = np.unravel_index(np.nanargmin(mean), mean.shape)
        wi, wj = np.unravel_index(np.nanargmax(mean), mean.shape)
        lines += [f"- best cell: P(c) = {grid[bi]:g}, P(m) = {grid[bj]:g}, mean total path "
                  f"{mean[bi, bj]:.1f}",
                  f"- worst cell: P(c) = {grid[wi]:g}, P(m) = {grid[wj]:g}, mean total path "
                  f"{mean[wi, wj]:.1f}"]
        with np.errstate(all="ignore"):
            by_pm = np.nanmean(mean, axis=0)
        lines += ["- mean over P(c) per P(m): " + ", ".join(
            f"{pm:g}: {v:.1f}" for pm, v in zip(grid, by_pm, strict=True))]
        lines += ["", "Mean final total path (rows P(c), columns P(m)):", "",
                  markdown_table(["P(c) \\ P(m)", *[f"{g:g}" for g in grid]],
                                 [[f"{pc:g}", *mean[i].tolist()] for i, pc in enumerate(grid)],
                                 digits=1)]
    lines += ["", *_timing(records, time.perf_counter() - t0, workers)]
    if iterations == GA_ITERATIONS:
        # Run time is not proportional to iterations (the constructive start is a fixed cost),
        # so the full sweep is projected only from runs of the full length.
        full = len(PROBABILITIES) ** 2 * EXPERIMENTS["convergence"].runs
        cpu = full * _planner_time(records) / max(len(records), 1) / 60
        lines.append(f"- the paper's full sweep ({full} runs) at this rate: {cpu:.1f} CPU "
                     f"minutes, {cpu / max(workers, 1):.1f} minutes on {workers} worker(s)")
    lines += ["", *_files(out, ("fig6.png", "fig6.csv", "fig7.png", "fig7.csv", "runs.csv",
                            "results.jsonl"))]
    return _summary(out, lines)


# ---- compare: Fig. 9 --------------------------------------------------------------------------
def random_start(base: Scene, rng: np.random.Generator, name: str = "",
                 attempts: int = 200) -> Scene:
    """``base`` with new, random start poses of the same objects (goals unchanged).

    Positions are uniform over the workspace (where the footprint fits) and headings uniform in
    [-180, 180), rounded to 0.1 like a measured pose. Objects are placed largest first, each on a
    pose free of those already placed (:func:`rearrange.geometry.sample_free_poses`, the scene's
    own placement rules); the scene is then built by :meth:`Scene.from_dict`, which checks it is
    well-formed. An arrangement that fails (no free pose, or rejected after rounding) is drawn
    again, up to ``attempts`` times.
    """
    from rearrange.geometry import sample_free_poses

    order = np.argsort(-base.areas, kind="stable")
    data = base.to_dict()
    data["name"] = name or f"{base.name}-random-start"
    for _ in range(attempts):
        lay = base.layout()
        for k in range(base.n):
            lay.lift(k)
        placed = True
        for k in order:
            free = sample_free_poses(lay, int(k), rng, count=128,
                                     thetas=rng.uniform(-180.0, 180.0, size=32).tolist())
            if len(free) == 0:
                placed = False
                break
            lay.move(int(k), np.round(free[0], 1))
        if not placed:
            continue
        for o, p in zip(data["objects"], lay.poses, strict=True):
            o["start"] = {"x": float(p[0]), "y": float(p[1]), "theta": float(p[2])}
        try:
            return Scene.from_dict(data)
        except InputError:
            continue
    raise RuntimeError(f"{base.name}: no random start arrangement in {attempts} attempts")


def compare_scenes(runs: int, seed: int = 0, base: Scene | None = None) -> list[Scene]:
    """Fig. 9's initial conditions: ``base`` (default the bundled example) itself, then
    ``runs - 1`` random start states of its objects (:func:`random_start`, stream ``(seed, r)``
    for run ``r``), all with ``base``'s goals."""
    sc = _example() if base is None else base
    out = [sc]
    for r in range(1, runs):
        out.append(random_start(sc, np.random.default_rng((seed, r)), f"{sc.name}-start-{r}"))
    return out


def compare_planners() -> list[str]:
    """Fig. 9's planners, then the project's default planner and ``dependency``/``exact`` when
    registered, each once."""
    from rearrange import planners

    names = [*FIG9_PLANNERS, planners.DEFAULT_PLANNER,
             *[p for p in STRONG_PLANNERS if p in planners.PLANNERS]]
    return list(dict.fromkeys(names))


def _improvement(base: Sequence[float | None], other: Sequence[float | None]) -> list[float]:
    """Per-run relative improvement ``(base - other) / base`` where both have a plan."""
    return [(b - o) / b for b, o in zip(base, other, strict=True)
            if b is not None and o is not None and b > 0]


def compare(
    out: Path, runs: int = 30, iterations: int = GA_ITERATIONS, seed: int = 0, workers: int = 1,
    scheduler: str | None = None, progress: bool = True,
    planners: Sequence[str] | None = None, time_limit: float = COMPARE_TIME_LIMIT,
) -> Path:
    """Section 3, Fig. 9: constructive vs GA vs greedy (and the project's best) over ``runs``
    initial conditions (:func:`compare_scenes`), every planner with seed ``seed + r`` on run ``r``.

    The GA gets ``iterations`` (default 300), the constructive heuristic and greedy their own
    (iteration- or construction-bounded) defaults, so these three are deterministic. The other
    planners (:func:`compare_planners`) get ``time_limit`` seconds each, like ``rearrange plan``;
    an anytime planner cut short by its clock may differ between machines. Improvement over
    greedy is the mean over runs of ``(greedy - planner) / greedy`` in total path, over the runs
    where both found a plan (the paper: GA 18 % better on average).
    """
    from rearrange.plotting import charts

    t0 = time.perf_counter()
    names = list(planners) if planners is not None else compare_planners()
    scenes = compare_scenes(runs, seed)
    (out / "scenes").mkdir(parents=True, exist_ok=True)
    for r, sc in enumerate(scenes):
        sc.save(out / "scenes" / f"run-{r:03d}.json")
    tasks = []
    for r, sc in enumerate(scenes):
        sd, bounds = sc.to_dict(), _bounds(sc)
        for name in names:
            ga = name == "ga"
            bounded = name in FIG9_PLANNERS
            key = f"compare/{name}/run={r}/seed={seed + r}"
            if ga:
                key += f"/iterations={iterations}"
            if not bounded:
                key += f"/time_limit={time_limit:g}"
            tasks.append(Task(
                key=key, scene=sd, planner=name, seed=seed + r,
                time_limit=None if bounded else time_limit,
                iterations=iterations if ga else None,
                params=_ga_params(iterations=iterations) if ga else {},
                meta={"run": r, "scene": sc.name}, bounds=bounds, keep_plan=True))
    records = _Run(out, workers, scheduler, progress).tasks(tasks, "compare")

    path: dict[str, list[float | None]] = {n: [None] * runs for n in names}
    for rec in records:
        path[rec["planner"]][rec["meta"]["run"]] = rec["path_length"] if rec["solved"] else None
    greedy = path.get("greedy")
    rows = []
    for rec in records:
        r, p = rec["meta"]["run"], rec["path_length"] if rec["solved"] else None
        g = greedy[r] if greedy is not None else None
        rows.append((r, rec["meta"]["scene"], rec["planner"], rec["seed"], rec["solved"], p,
                     rec["actions"], rec["buffer_moves"], rec["direct_path"],
                     (g - p) / g if (g and p is not None) else None, rec["time_s"],
                     rec["status"]))
    write_csv(out / "fig9.csv", ("run", "scene", "planner", "seed", "solved", "path_length",
                                 "actions", "buffer_moves", "direct_path",
                                 "improvement_vs_greedy", "time_s", "status"), rows)
    groups = {n: [math.nan if v is None else v for v in path[n]] for n in names}
    _save(charts.boxplots(groups, ylabel="total path",
                          title=f"Fig. 9: total path over {runs} initial conditions"),
          out / "fig9.png")

    table = []
    for n in names:
        ok = [v for v in path[n] if v is not None]
        recs = [r for r in records if r["planner"] == n]
        imp = _improvement(greedy, path[n]) if greedy is not None and n != "greedy" else []
        table.append((n, f"{len(ok)}/{runs}", float(np.mean(ok)) if ok else None,
                      float(np.median(ok)) if ok else None,
                      float(np.mean([r["actions"] for r in recs if r["solved"]]))
                      if ok else None,
                      100 * float(np.mean(imp)) if imp else None,
                      f"{sum(i > 0 for i in imp)}/{len(imp)}" if imp else "-",
                      float(np.mean([r["time_s"] or 0.0 for r in recs]))))
    lines = ["# Constructive vs GA vs greedy (paper, section 3; Fig. 9)", "",
             f"{runs} initial conditions: the bundled example's start and goal, then random "
             f"start states of its objects with its goals (seed {seed}); planner seeds "
             f"{seed}..{seed + runs - 1}; GA {iterations} iterations; "
             f"{', '.join(n for n in names if n not in FIG9_PLANNERS) or 'no other planner'} "
             f"with a {time_limit:g} s time limit.", "",
             markdown_table(("planner", "solved", "mean path", "median path", "mean actions",
                             "improvement over greedy %", "better than greedy",
                             "mean time s"), table), ""]
    if greedy is not None:
        for n in names:
            imp = _improvement(greedy, path[n]) if n != "greedy" else []
            if imp:
                lines.append(f"- {n} vs greedy: mean improvement in total path "
                             f"{100 * np.mean(imp):+.1f} % (range {100 * min(imp):+.1f} to "
                             f"{100 * max(imp):+.1f} %; shorter in {sum(i > 0 for i in imp)} of "
                             f"{len(imp)} runs)" + ("; the paper reports +18 % for its GA"
                                                    if n == "ga" else ""))
    lines += ["", *_timing(records, time.perf_counter() - t0, workers), "",
              *_files(out, ("fig9.png", "fig9.csv", "results.jsonl")),
              "- `scenes/run-NNN.json`: the initial conditions"]
    return _summary(out, lines)


# ---- best: Fig. 8 -----------------------------------------------------------------------------
def best(
    out: Path, runs: int = 5, iterations: int = GA_ITERATIONS, seed: int = 0, workers: int = 1,
    scheduler: str | None = None, progress: bool = True,
) -> Path:
    """Section 3, Fig. 8: the best GA plan on the bundled example out of ``runs`` seeds.

    "Best" is the shortest total path (ties: the lowest seed). The plan is drawn step by step
    (:func:`rearrange.plotting.draw_plan_steps`) and as one overview
    (:func:`rearrange.plotting.draw_plan`), saved as ``best_plan.json`` and listed as an instruction
    table (Table 4's columns). The paper's plan has nine steps and fitness 2497 (its units).
    """
    from rearrange.plotting import draw_plan, draw_plan_steps

    t0 = time.perf_counter()
    scene = _example()
    bounds = _bounds(scene)
    tasks = [Task(key=f"best/ga/seed={seed + r}/iterations={iterations}", scene=scene.to_dict(),
                  planner="ga", seed=seed + r, time_limit=None, iterations=iterations,
                  params=_ga_params(iterations=iterations), meta={"run": r}, bounds=bounds,
                  keep_plan=True)
             for r in range(runs)]
    records = _Run(out, workers, scheduler, progress).tasks(tasks, "best")
    rows = [(r["seed"], r["solved"], r["path_length"], r["actions"], r["buffer_moves"],
             r["time_s"]) for r in records]
    write_csv(out / "runs.csv", ("seed", "solved", "path_length", "actions", "buffer_moves",
                                 "time_s"), rows)
    lines = ["# Best GA plan on the bundled example (paper, section 3; Fig. 8)", "",
             f"Best of {runs} GA run(s) (seeds {seed}..{seed + runs - 1}), {iterations} "
             "iterations each.", "",
             markdown_table(("seed", "solved", "total path", "actions", "buffer moves",
                             "time s"), rows), ""]
    solved = [r for r in records if r["solved"]]
    if solved:
        top = min(solved, key=lambda r: (r["path_length"], r["seed"]))
        plan = Plan.from_dict(top["plan"])
        check = validate(plan)
        plan.save(out / "best_plan.json")
        write_csv(out / "table.csv", INSTRUCTION_COLUMNS, instructions(plan))
        _save(draw_plan_steps(plan), out / "fig8_steps.png")
        _save(draw_plan(plan), out / "fig8.png")
        m = check.metrics
        lines += [f"Best: seed {top['seed']}, {m.actions} steps ({m.buffer_moves} to buffers), "
                  f"total path {m.path_length:.2f} (direct-path bound "
                  f"{bounds['direct_path']:.1f}), valid: {check.valid}. The paper's best GA plan "
                  "has 9 steps.", "", _instruction_markdown(plan), ""]
    else:
        lines += ["No run found a plan.", ""]
    lines += [*_timing(records, time.perf_counter() - t0, workers), "",
              *_files(out, ("fig8.png", "fig8_steps.png", "best_plan.json", "table.csv",
                            "runs.csv", "results.jsonl"))]
    return _summary(out, lines)


# ---- entry point ------------------------------------------------------------------------------
def _summary(out: Path, lines: Sequence[str]) -> Path:
    path = out / SUMMARY
    write_text(path, "\n".join(lines).rstrip() + "\n")
    return path


@dataclass(frozen=True)
class Experiment:
    """A registered experiment: ``run(out, runs, iterations, **common) -> summary path``, the
    paper's number of ``runs`` and whether ``iterations`` are GA iterations (default
    :data:`GA_ITERATIONS`) or the experiment's own cap (default: its own)."""

    name: str
    description: str
    run: Callable[..., Path]
    runs: int
    ga_iterations: bool = True


#: The experiments ``rearrange experiment NAME`` knows. Default runs: one constructive run
#: (Figs. 4-5 show one), 10 per grid cell (section 3), 30 initial conditions (Fig. 9), 5 GA
#: seeds for the best plan (ours).
EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        Experiment("constructive", "section 2.3, Figs. 4-5, Table 4: the constructive "
                   "heuristic's solution set on the bundled example", constructive, 1, False),
        Experiment("convergence", "section 3, Figs. 6-7: GA convergence over the 11 x 11 grid "
                   "of P(c), P(m)", convergence, 10),
        Experiment("compare", "section 3, Fig. 9: constructive vs GA vs greedy (and the "
                   "project's best) over random start states", compare, 30),
        Experiment("best", "section 3, Fig. 8: the best GA plan on the example out of several "
                   "seeds", best, 5),
    )
}


def run_experiment(
    name: str, output_dir: str | Path, *, runs: int | None = None, iterations: int | None = None,
    seed: int = 0, workers: int = 1, scheduler: str | None = None, progress: bool = True,
) -> Path:
    """Run experiment ``name`` (a key of :data:`EXPERIMENTS`) into ``output_dir``.

    ``runs`` and ``iterations`` default to the paper's (:attr:`Experiment.runs`,
    :data:`GA_ITERATIONS`; for ``constructive``, ``iterations`` caps the heuristic's iterations
    and defaults to its own cap). Returns the path of ``summary.md``.
    """
    spec = EXPERIMENTS.get(name)
    if spec is None:
        raise InputError("experiment",
                         f"unknown experiment {name!r} (known: {', '.join(EXPERIMENTS)})")
    if runs is not None and runs < 1:
        raise InputError("runs", "must be >= 1")
    if iterations is not None and iterations < 0:
        raise InputError("iterations", "must be >= 0")
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    n = spec.runs if runs is None else runs
    its = GA_ITERATIONS if iterations is None and spec.ga_iterations else iterations
    summary = spec.run(out, n, its, seed=seed, workers=workers, scheduler=scheduler,
                       progress=progress)
    return _link_pages(out, summary)


def _link_pages(out: Path, summary: Path) -> Path:
    """The viewer pages of the best and worst run of the folder, linked from its summary."""
    from rearrange.experiments.runner import RESULTS, read_records
    from rearrange.viewer import link_best_and_worst

    lines = link_best_and_worst(read_records(out / RESULTS).values(), out)
    if lines:
        text = summary.read_text(encoding="utf-8").rstrip("\n")
        write_text(summary, text + "\n\n" + "\n".join(lines) + "\n")
    return summary
