"""``rearrange bench``: planners on a benchmark suite, reported against the contract's lower bounds.

Pass 1 builds each instance's scene and lower bounds once (``scenes.jsonl``), pass 2 runs every
planner on it (``results.jsonl``); both resume. Tables (CSV, Markdown) and box plots follow.
What each column means: ``docs/benchmarks.md``.
"""

from __future__ import annotations

import csv
import io
import math
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rearrange.errors import InputError
from rearrange.experiments import suites
from rearrange.experiments.runner import RESULTS, Task, check_scheduler, failed_run, run_tasks
from rearrange.experiments.suites import Instance, cell_label
from rearrange.io import read_json, write_bytes, write_json, write_text

SCENES = "scenes.jsonl"
CONFIG = "bench.json"
#: Settings that shape finished records: a resumed run must agree on them.
_CONFIG_KEYS = ("suite", "runs", "seed", "time_limit", "bound_time")

INSTANCE_COLUMNS = ("instance", "cell", "planner", "status", "solved", "valid", "actions",
                    "action_bound", "actions_ratio", "buffer_moves", "path_length",
                    "loaded_path", "direct_path", "path_ratio", "loaded_ratio", "path_bound",
                    "path_gap", "time_s",
                    "over_time", "n", "n_misplaced", "density", "fvs_optimal", "error")
SUMMARY_COLUMNS = ("cell", "planner", "instances", "solved", "success_rate", "invalid",
                   "actions_mean", "action_bound_mean", "actions_ratio_mean",
                   "actions_ratio_max", "path_length_mean", "path_ratio_mean",
                   "loaded_ratio_mean", "path_gap_mean", "path_gap_count", "buffer_moves_mean",
                   "time_mean", "time_max", "over_time")


@dataclass(frozen=True)
class InstanceTask:
    """Build one instance's scene and its lower bounds (pass 1; picklable)."""

    key: str
    instance: Instance
    bound_time: float


def describe_instance(task: InstanceTask) -> dict[str, Any]:
    """The scene JSON of ``task.instance`` with its size, density and lower bounds.

    A scene that cannot be built (e.g. a generator that cannot reach the density) gives a record
    with ``error`` set, and the instance is left out of the planner runs.
    """
    from rearrange.bounds import lower_bounds

    rec: dict[str, Any] = {"key": task.key, "cell": task.instance.cell, "error": ""}
    try:
        scene = task.instance.scene()
    except Exception as exc:  # recorded: one unbuildable instance must not end the benchmark
        rec["error"] = f"{type(exc).__name__}: {exc}"
        return rec
    t0 = time.perf_counter()
    b = lower_bounds(scene, time_limit=task.bound_time)
    rec.update(scene=scene.to_dict(), n=scene.n, n_misplaced=b.n_misplaced,
               density=scene.density, direct_path=b.direct_path, action_bound=b.action_bound,
               fvs_size=b.fvs.size, fvs_optimal=b.fvs.optimal,
               bound_time_s=time.perf_counter() - t0)
    return rec


@dataclass(frozen=True)
class BenchReport:
    """What :func:`run_bench` produced: the records, the tables and the files written."""

    out_dir: Path
    suite: str
    planners: tuple[str, ...]
    instances: list[dict[str, Any]]
    records: list[dict[str, Any]]
    rows: list[dict[str, Any]]
    summary: list[dict[str, Any]]
    markdown: str
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def failures(self) -> list[dict[str, Any]]:
        """Records whose plan failed validation or whose planner raised."""
        return [r for r in self.records if failed_run(r)]

    @property
    def ok(self) -> bool:
        """No invalid plan, no planner error and every instance built."""
        return not self.failures and not any(i["error"] for i in self.instances)

    def __str__(self) -> str:
        return self.markdown


def _check_config(out: Path, config: dict[str, Any]) -> None:
    path = out / CONFIG
    if not path.exists():
        return
    old = read_json(path)
    if not isinstance(old, dict):
        raise InputError("out_dir", f"{path} is not a bench settings file")
    diff = [k for k in _CONFIG_KEYS if old.get(k) != config[k]]
    if diff:
        what = ", ".join(f"{k} {old.get(k)!r} != {config[k]!r}" for k in diff)
        raise InputError("out_dir", f"{out} holds a bench run with other settings ({what}); "
                         "use another folder or delete it")


def _mean(values: Sequence[float]) -> float | None:
    return statistics.fmean(values) if values else None


def _rows(instances: list[dict[str, Any]], records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    by_key = {i["key"]: i for i in instances}
    rows = []
    for r in records:
        inst = by_key[r["meta"]["instance"]]
        row = {c: r.get(c) for c in INSTANCE_COLUMNS}
        row.update(instance=inst["key"], cell=cell_label(inst["cell"]))
        row.update({f"cell_{k}": v for k, v in inst["cell"].items()})
        rows.append(row)
    return rows


def _summary(rows: list[dict[str, Any]], planners: Sequence[str],
             cells: Sequence[str]) -> list[dict[str, Any]]:
    out = []
    for cell in (*cells, "all"):
        for p in planners:
            group = [r for r in rows if r["planner"] == p and (cell == "all" or r["cell"] == cell)]
            if not group:
                continue
            ok = [r for r in group if r["solved"]]

            def col(name: str, rows_: list[dict[str, Any]] = ok) -> list[float]:
                return [float(r[name]) for r in rows_ if r[name] is not None]

            ratios = col("actions_ratio")
            times = col("time_s", group)
            out.append({
                "cell": cell, "planner": p, "instances": len(group), "solved": len(ok),
                "success_rate": len(ok) / len(group),
                "invalid": sum(failed_run(r) for r in group),
                "actions_mean": _mean(col("actions")),
                "action_bound_mean": _mean(col("action_bound", group)),
                "actions_ratio_mean": _mean(ratios),
                "actions_ratio_max": max(ratios) if ratios else None,
                "path_length_mean": _mean(col("path_length")),
                "path_ratio_mean": _mean(col("path_ratio")),
                "loaded_ratio_mean": _mean(col("loaded_ratio")),
                "path_gap_mean": _mean(col("path_gap")),
                "path_gap_count": len(col("path_gap")),
                "buffer_moves_mean": _mean(col("buffer_moves")),
                "time_mean": _mean(times), "time_max": max(times) if times else None,
                "over_time": sum(bool(r["over_time"]) for r in group),
            })
    return out


def _csv(rows: list[dict[str, Any]], columns: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: "" if r.get(k) is None else r.get(k) for k in columns})
    return buf.getvalue()


def _fmt(x: float | None, digits: int = 3) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _gap(s: dict[str, Any]) -> str:
    """The path gap column: mean and, when not every solved instance has a bound, the count."""
    if not s["path_gap_count"]:
        return "–"
    text = _fmt(s["path_gap_mean"])
    return text if s["path_gap_count"] == s["solved"] else f"{text} [{s['path_gap_count']}]"


def _markdown(config: dict[str, Any], instances: list[dict[str, Any]],
              summary: list[dict[str, Any]]) -> str:
    built = [i for i in instances if not i["error"]]
    cells = {cell_label(i["cell"]) for i in built}
    proven = sum(bool(i.get("fvs_optimal")) for i in built)
    lines = [
        f"# Benchmark: suite `{config['suite']}`", "",
        f"Planners: {', '.join(config['planners'])}; time limit {config['time_limit']:g} s per "
        f"run; seed {config['seed']}; {len(built)} instances in {len(cells)} cells "
        f"({proven} with a proven minimum feedback vertex set).", "",
        "Ratios are to the lower bounds: actions / (n_misplaced + |MFVS|), path length / "
        "Σ‖start − goal‖ and path length / path bound (the proven shortest path of any plan "
        "with as many actions, `rearrange.bounds.path`, any size: docs/bounds.md; when some "
        "solved instances have none, the count of those with one is in brackets). Means over "
        "each planner's solved instances; times over all runs.",
        "",
        "| cell | planner | solved | actions | actions / bound (mean, max) | path / direct "
        "| path / path bound | buffer moves | time s (mean, max) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        lines.append(
            f"| {s['cell']} | {s['planner']} | {s['solved']}/{s['instances']} "
            f"| {_fmt(s['actions_mean'], 1)} "
            f"| {_fmt(s['actions_ratio_mean'])}, {_fmt(s['actions_ratio_max'])} "
            f"| {_fmt(s['path_ratio_mean'])} | {_gap(s)} | {_fmt(s['buffer_moves_mean'], 1)} "
            f"| {_fmt(s['time_mean'])}, {_fmt(s['time_max'])} |")
    bad = [i for i in instances if i["error"]]
    totals = [s for s in summary if s["cell"] == "all"]
    problems = [f"- instance {i['key']}: {i['error']}" for i in bad]
    problems += [f"- {s['planner']}: {s['invalid']} invalid plans or planner errors "
                 "(see instances.csv)" for s in totals if s["invalid"]]
    problems += [f"- {s['planner']}: {s['over_time']} runs well past the time limit "
                 f"(longest {s['time_max']:.1f} s)" for s in totals if s["over_time"]]
    if problems:
        lines += ["", "Problems:", *problems]
    return "\n".join(lines) + "\n"


#: Cells per panel of a box plot before it is split into one panel per value of the first key.
PANEL_CELLS = 8


def _panels(cells: Sequence[str]) -> list[tuple[str, list[str]]]:
    """Cells split into ``(panel title, cells)``: one panel when few, else one per value of the
    first cell key (``density=0.3 ...``), else chunks of :data:`PANEL_CELLS`."""
    if len(cells) <= PANEL_CELLS:
        return [("", list(cells))]
    groups: dict[str, list[str]] = {}
    for c in cells:
        groups.setdefault(c.split(" ")[0], []).append(c)
    if 1 < len(groups) <= PANEL_CELLS and all(" " in c for c in cells):
        return list(groups.items())
    return [("", list(cells[i:i + PANEL_CELLS])) for i in range(0, len(cells), PANEL_CELLS)]


def plot_boxes(rows: list[dict[str, Any]], metric: str, planners: Sequence[str],
               cells: Sequence[str], ylabel: str, title: str = "") -> bytes:
    """A PNG of box plots of ``metric`` over solved instances, per cell and planner.

    Many cells are drawn as stacked panels sharing the y axis (e.g. one per density). Drawn on a
    bare Agg canvas, so no global matplotlib state (backend, pyplot figures) changes.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    panels = _panels(cells)
    width = len(planners) + 1
    most = max((len(c) for _, c in panels), default=1)
    fig = Figure(figsize=(min(14.0, max(6.0, 0.45 * most * width + 2.0)),
                          1.2 + 2.3 * len(panels)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(panels), 1, squeeze=False, sharey=True)[:, 0]
    colors = [f"C{j % 10}" for j in range(len(planners))]
    for ax, (head, group) in zip(axes, panels, strict=True):
        drawn = False
        for j, p in enumerate(planners):
            data, pos = [], []
            for c, cell in enumerate(group):
                vals = [float(r[metric]) for r in rows if r["planner"] == p
                        and r["cell"] == cell and r["solved"] and r[metric] is not None]
                if vals:
                    data.append(vals)
                    pos.append(c * width + j)
            if data:
                drawn = True
                ax.boxplot(data, positions=pos, widths=0.7, patch_artist=True,
                           manage_ticks=False, boxprops={"facecolor": colors[j], "alpha": 0.6},
                           medianprops={"color": "black"}, flierprops={"markersize": 3})
        ax.axhline(1.0, color="grey", linestyle=":", linewidth=1)  # the lower bound itself
        ax.set_xticks([c * width + (len(planners) - 1) / 2 for c in range(len(group))])
        labels = [c[len(head):].strip() or c for c in group] if head else group
        ax.set_xticklabels(labels, fontsize=8, rotation=0 if head else 20,
                           ha="center" if head else "right")
        ax.set_xlim(-1, len(group) * width - 1)
        ax.set_ylabel(ylabel if not head else f"{head}\n{ylabel}", fontsize=9)
        if not drawn:
            ax.text(0.5, 0.5, "no solved instances", ha="center", va="center",
                    transform=ax.transAxes, color="grey")
    if title:
        fig.suptitle(title)
    axes[0].legend(handles=[Patch(facecolor=colors[j], alpha=0.6, label=p)
                            for j, p in enumerate(planners)], fontsize=8, loc="upper left")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return buf.getvalue()


def run_bench(
    suite: str,
    planners: list[str],
    out_dir: Path,
    time_limit: float = 10.0,
    runs: int = 10,
    workers: int = 1,
    scheduler: str | None = None,
    seed: int = 0,
    progress: bool = True,
    bound_time: float | None = None,
) -> BenchReport:
    """Benchmark ``planners`` on ``suite`` (:mod:`rearrange.experiments.suites`) into ``out_dir``.

    Every planner run gets ``time_limit`` seconds and seed ``seed``; instance seeds start at
    ``seed`` too. ``bound_time`` is the time limit of each instance's lower bounds (default
    ``time_limit``). Unknown suites or planners, an unreachable scheduler and an output folder
    holding a run with other settings raise :class:`InputError` before anything is written.
    """
    from rearrange import planners as registry

    names = list(dict.fromkeys(planners))
    if not names:
        raise InputError("planners", f"name at least one planner (known: "
                         f"{', '.join(registry.PLANNERS)})")
    for p in names:
        if p not in registry.PLANNERS:
            raise InputError("planners", f"unknown planner {p!r} (known: "
                             f"{', '.join(registry.PLANNERS)})")
    if not (time_limit > 0 and math.isfinite(time_limit)):
        raise InputError("time_limit", "must be a positive number of seconds")
    btime = time_limit if bound_time is None else bound_time
    instances = suites.suite(suite, runs, seed)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("out_dir", f"{out} exists and is not a folder")
    if scheduler is not None:
        check_scheduler(scheduler)
    config = {"suite": suite, "planners": names, "runs": runs, "seed": seed,
              "time_limit": time_limit, "bound_time": btime}
    _check_config(out, config)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / CONFIG, config)

    described = run_tasks([InstanceTask(i.name, i, btime) for i in instances], out, workers,
                          scheduler, progress, fn=describe_instance, filename=SCENES,
                          label="scenes")
    built = [d for d in described if not d["error"]]
    tasks = [
        Task(key=f"{d['key']}/{p}", scene=d["scene"], planner=p, seed=seed,
             time_limit=time_limit, meta={"instance": d["key"], "cell": d["cell"]},
             bounds={"action_bound": d["action_bound"], "direct_path": d["direct_path"],
                     "fvs_optimal": d["fvs_optimal"]}, keep_plan=True)
        for d in built for p in names
    ]
    records = run_tasks(tasks, out, workers, scheduler, progress, filename=RESULTS, label="runs")

    cells = list(dict.fromkeys(cell_label(d["cell"]) for d in built))
    rows = _rows(described, records)
    summary = _summary(rows, names, cells)
    cell_keys = list(dict.fromkeys(f"cell_{k}" for d in built for k in d["cell"]))
    inst_cols = [*INSTANCE_COLUMNS[:2], *cell_keys, *INSTANCE_COLUMNS[2:]]
    from rearrange.viewer import link_best_and_worst

    markdown = _markdown(config, described, summary)
    pages = link_best_and_worst(records, out)
    if pages:
        markdown += "\n" + "\n".join(pages) + "\n"
    files = {"results": out / RESULTS, "scenes": out / SCENES, "config": out / CONFIG,
             "instances": out / "instances.csv", "summary_csv": out / "summary.csv",
             "summary_md": out / "summary.md", "actions_plot": out / "actions_ratio.png",
             "path_plot": out / "path_ratio.png"}
    write_text(files["instances"], _csv(rows, inst_cols))
    write_text(files["summary_csv"], _csv(summary, SUMMARY_COLUMNS))
    write_text(files["summary_md"], markdown)
    for metric, ylabel in (("actions", "actions / action bound"),
                           ("path", "path length / direct path")):
        write_bytes(files[f"{metric}_plot"], plot_boxes(
            rows, f"{metric}_ratio", names, cells, ylabel, f"suite {suite}: {ylabel}"))
    return BenchReport(out, suite, tuple(names), described, records, rows, summary, markdown,
                       files)
