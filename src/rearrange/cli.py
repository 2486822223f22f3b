"""The ``rearrange`` command line: thin, it parses, calls the library and prints.

Exit codes (contract): 0 success; 1 no valid plan / invalid plan; 2 bad input or usage. Bad input
is one line on stderr naming the file and the field; nothing is written then.
"""

from __future__ import annotations

import functools
import importlib
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console
from rich.table import Table

from rearrange import planners as _planners
from rearrange.errors import InputError, one_line
from rearrange.experiments.paper import EXPERIMENTS
from rearrange.experiments.suites import FOLDER_SUITES, SUITES
from rearrange.formats import FORMATS
from rearrange.generate import SHAPES

app = typer.Typer(
    name="rearrange",
    help="Plan collision-free pick-and-place rearrangements on a work plane, and check them.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
# Off a terminal (pipes, CI, files) lines are not wrapped at 80 columns: they stay parseable.
out = Console(highlight=False, soft_wrap=True, width=None if sys.stdout.isatty() else 200)
err = Console(stderr=True, highlight=False, soft_wrap=True)

F = TypeVar("F", bound=Callable[..., Any])


def _one_of(names: Any) -> str:
    """``"a, b or c"``: the keys of a registry as help text reads them."""
    names = list(names)
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} or {names[-1]}"


# Help texts derived from the registries (planners, suites, experiments, formats).
_PLANNER_HELP = (f"Planner: {_one_of(_planners.PLANNERS)} (see `rearrange planners`); "
                 f"default: the strongest, {_planners.DEFAULT_PLANNER}.")
_SUITE_HELP = "Suite: " + "; ".join(f"{s.name} ({s.description})"
                                    for s in (*SUITES.values(), *FOLDER_SUITES.values())) + "."
_EXPERIMENT_HELP = "Experiment: " + "; ".join(f"{e.name} ({e.description}, {e.runs} run"
                                              f"{'s' if e.runs > 1 else ''} by default)"
                                              for e in EXPERIMENTS.values()) + "."
#: The ``--params`` example of ``rearrange plan --help`` (a test runs it as written).
PARAMS_EXAMPLE = ("ga", '{"mutation": 0.2, "constructive": {"population": 10}}')
_PARAMS_HELP = ("Planner parameters as JSON, nested for a planner's parts (`rearrange planners "
                f"--params` lists them), e.g. --planner {PARAMS_EXAMPLE[0]} "
                f"--params '{PARAMS_EXAMPLE[1]}'.")
_FORMAT_HELP = "Foreign files: " + _one_of(f.instance for f in FORMATS.values()) + "."


#: Library argument names (the fields of its InputErrors) and the options that set them.
_FLAGS = {
    "n": "--objects", "density": "--density", "shape": "--shape", "width": "--width",
    "height": "--height", "aspect": "--aspect", "clearance": "--clearance",
    "suite": "--suite", "runs": "--runs", "iterations": "--iterations", "workers": "--workers",
    "scheduler": "--scheduler", "planners": "--planners", "time_limit": "--time-limit",
    "out_dir": "--output", "experiment": "NAME",
    "classes": "--classes", "tray": "--tray", "keep_out": "--keep-out", "tray_only": "--tray-only",
}


def _as_cli(exc: InputError) -> InputError:
    """A library argument error named after the option that set the argument."""
    if exc.source is None and exc.field in _FLAGS:
        return InputError(_FLAGS[exc.field], exc.message)
    return exc


def _fail(message: str | list[str], code: int = 2) -> None:
    """Print ``message`` (each of a list's lines) as one short line and exit with ``code``."""
    for line in [message] if isinstance(message, str) else message:
        err.print(one_line(line), markup=False)
    raise typer.Exit(code)


def guarded(fn: F) -> F:
    """Turn :class:`InputError` into one stderr line and exit code 2."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except InputError as exc:
            exc = _as_cli(exc)
            _fail(f"rearrange: {exc}" if not exc.source else str(exc))
        except KeyboardInterrupt:
            _fail("rearrange: interrupted", 130)
        except OSError as exc:  # an output that cannot be written: the disk, not a bug
            source = str(exc.filename) if exc.filename else "rearrange"
            _fail(str(InputError("", str(exc.strerror or exc), source)))
        return None

    return wrapper  # type: ignore[return-value]


def _check_output(path: Path | None, option: str, suffixes: tuple[str, ...] = ()) -> None:
    """Fail early (before any work) on an output path that cannot be written."""
    if path is None:
        return
    if path.exists() and path.is_dir():
        raise InputError(option, f"{path} is a directory, expected a file")
    if suffixes and path.suffix.lower() not in suffixes:
        raise InputError(option, f"{path}: expected a {' or '.join(suffixes)} file")
    parent = path.parent if str(path.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise InputError(option, f"{parent} is not a folder")


def _check_planner(name: str, option: str) -> None:
    """A registered planner name, or an InputError naming the option and the known ones."""
    from rearrange import planners

    if name not in planners.PLANNERS:
        known = ", ".join(planners.PLANNERS)
        raise InputError(option, f"unknown planner {name!r} (known: {known})")


def _check_time_limit(seconds: float) -> None:
    if not (seconds > 0 and math.isfinite(seconds)):
        raise InputError("--time-limit", "must be a positive number of seconds")


def _load_any(path: Path) -> Any:
    """A Plan or a Scene, by the file's ``format`` (or its keys)."""
    from rearrange.io import read_json
    from rearrange.plans import Plan
    from rearrange.scene import Scene

    data = read_json(path)
    if isinstance(data, dict) and (
        data.get("format") == "rearrange-plan/1" or ("actions" in data and "scene" in data)
    ):
        return Plan.from_dict(data, str(path))
    if isinstance(data, dict) and data.get("format", "rearrange-scene/1") != "rearrange-scene/1":
        raise InputError("format", f"unknown format {data.get('format')!r}", str(path))
    return Scene.from_dict(data, str(path))


class _ProgressStop:
    """Wraps a stopping criterion to advance a progress bar over the time budget."""

    def __init__(self, inner: Any, progress: Any, task: Any, budget: float):
        self.inner, self.progress, self.task, self.budget = inner, progress, task, budget
        self.t0 = time.perf_counter()
        self.best = math.inf

    def __call__(self, best_cost: float) -> bool:
        self.best = min(self.best, best_cost)
        done = time.perf_counter() - self.t0
        best = f"best {self.best:.1f}" if math.isfinite(self.best) else "searching"
        self.progress.update(self.task, completed=min(done, self.budget), status=best)
        return bool(self.inner(best_cost))

    def improved(self, plan: Any) -> None:
        """Pass a better plan on to the wrapped criterion."""
        from rearrange.stop import notify

        notify(self.inner, plan)

    def remaining(self) -> float:
        from rearrange.stop import remaining

        return remaining(self.inner)


def _fmt_pose(p: Any) -> str:
    return f"({p.x:g}, {p.y:g}, {p.theta:g})"


def print_plan(plan: Any) -> None:
    """The plan as a table (step, object, from, to, goal/buffer)."""
    table = Table(
        title=f"plan by {plan.planner} ({len(plan.actions)} actions)", title_justify="left"
    )
    table.add_column("step", justify="right")
    table.add_column("object", justify="right")
    table.add_column("from (x, y, theta)")
    table.add_column("to (x, y, theta)")
    table.add_column("goal/buffer")
    for k, (a, to) in enumerate(zip(plan.actions, plan.targets(), strict=True), start=1):
        table.add_row(str(k), str(a.object), _fmt_pose(a.pick), _fmt_pose(a.place), to)
    out.print(table)


def print_metrics(plan: Any) -> None:
    """The contract's metrics of ``plan``, one per line."""
    from rearrange.metrics import plan_metrics

    m = plan_metrics(plan)
    out.print(f"path_length: {m.path_length:.2f}")
    out.print(f"loaded_path: {m.loaded_path:.2f}")
    out.print(f"empty_path: {m.empty_path:.2f}")
    out.print(f"actions: {m.actions}")
    out.print(f"buffer_moves: {m.buffer_moves}")
    if plan.planning_time_s is not None:
        out.print(f"planning_time_s: {plan.planning_time_s:.3f}")


def print_bounds(scene: Any, plan: Any, known_bound: Any = None) -> None:
    """The lower bounds next to the plan: the contract's action bound and, on scenes small
    enough for it, the proven path bound for as many actions (:mod:`rearrange.bounds.path`)."""
    from rearrange.bounds import lower_bounds
    from rearrange.bounds.path import path_bound
    from rearrange.metrics import plan_metrics

    bound = known_bound if isinstance(known_bound, int) else lower_bounds(
        scene, time_limit=1.0).action_bound
    out.print(f"action_bound: {bound}")
    pb = path_bound(scene, actions=len(plan.actions))
    if pb is not None:
        length = plan_metrics(plan).path_length
        above = 100.0 * (length / pb.value - 1.0) if pb.value > 0 else 0.0
        out.print(f"path_bound: {pb.value:.2f} (no plan of at most {pb.actions} actions is "
                  f"shorter; this one is {above:.1f} % longer)")


def _write_certificate(sc: Any, path: Path) -> None:
    """The infeasibility proof's certificate of ``sc``, written to ``path`` (recomputed: the
    proof is deterministic)."""
    from rearrange.bounds.reach import certificate, prove_infeasible
    from rearrange.io import write_json

    proof = prove_infeasible(sc)
    if proof is not None:
        write_json(path, certificate(sc, proof.reach))
        err.print(f"certificate written to {path}", markup=False)


@app.command("plan")
@guarded
def plan_cmd(
    scene: Annotated[
        Path | None, typer.Argument(help="Scene file (default: the bundled example).")
    ] = None,
    planner: Annotated[
        str | None,
        typer.Option(
            "--planner",
            "-p",
            help=_PLANNER_HELP,
        ),
    ] = None,
    seed: Annotated[int, typer.Option(help="Random seed: same seed, same plan.")] = 0,
    time_limit: Annotated[
        float, typer.Option("--time-limit", "-t", help="Seconds the planner may use.")
    ] = 10.0,
    iterations: Annotated[
        int | None,
        typer.Option(help="Iteration cap for iterative planners. A dependency-planner run that "
                          "the time limit ended is reproduced exactly by the same --seed, "
                          "--iterations set to the count it printed and a time limit long "
                          "enough to finish them."),
    ] = None,
    params: Annotated[
        str | None, typer.Option(help=_PARAMS_HELP)
    ] = None,
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="Write the plan (JSON) here.")
    ] = None,
    plot: Annotated[Path | None, typer.Option(help="Draw the plan to this PNG file.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print only the metrics.")] = False,
    cycle_time: Annotated[
        bool, typer.Option("--cycle-time", help="Also print the robot cycle time estimate "
                                                 "(`rearrange export`'s defaults).")
    ] = False,
    certificate: Annotated[
        Path | None, typer.Option(help="When the outcome is infeasible, write the proof's "
                                       "certificate (rearrange-certificate/1, docs/reach.md).")
    ] = None,
) -> None:
    """Plan a scene; print the plan table and its metrics."""
    from rearrange import api, planners
    from rearrange.scene import Scene
    from rearrange.stop import make_stop

    _check_time_limit(time_limit)
    if iterations is not None and iterations < 0:
        raise InputError("--iterations", "must be >= 0")
    _check_output(output, "--output", (".json",))
    _check_output(plot, "--plot", (".png",))
    _check_output(certificate, "--certificate", (".json",))
    name = planner or planners.DEFAULT_PLANNER
    _check_planner(name, "--planner")
    par: Any = None
    if params:
        from rearrange.io import parse_json

        try:
            par = parse_json(params, "--params")
        except InputError as exc:
            field = f"--params.{exc.field}" if exc.field else "--params"
            raise InputError(field, exc.message) from None
        if not isinstance(par, dict):
            raise InputError("--params", "must be a JSON object")
    sc = Scene.load(scene) if scene is not None else api.example_scene()
    par = api.make_params(name, par)
    stop: Any = make_stop(time_limit, iterations)
    if err.is_terminal and not quiet:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        with Progress(
            TextColumn(f"planning ({name})"),
            BarColumn(),
            TimeElapsedColumn(),
            TextColumn("{task.fields[status]}"),
            console=err,
            transient=True,
        ) as progress:
            task = progress.add_task("plan", total=time_limit, status="")
            result = api.plan(
                sc, name, seed, params=par, stop=_ProgressStop(stop, progress, task, time_limit)
            )
    else:
        result = api.plan(sc, name, seed, params=par, stop=stop)
    if result.plan is None:
        if certificate is not None and result.status is result.status.INFEASIBLE:
            _write_certificate(sc, certificate)
        _fail(
            f"rearrange: {result.status.value} ({name}): "
            f"{result.message or 'no reason given'}",
            1,
        )
        return
    if not quiet:
        print_plan(result.plan)
    print_metrics(result.plan)
    print_bounds(sc, result.plan, result.info.get("action_bound"))
    out.print(f"status: {result.status.value}")
    note = (" (this plan comes from an iteration the time limit cut short; no --iterations "
            "value reproduces it)" if result.info.get("cut_short") else "")
    if result.info.get("fvs_cut") or result.info.get("reverse_fvs_cut"):
        note += (" (the minimum-FVS search used all its fvs_time and a set that depends on the "
                 "graph alone was taken; where that search finishes, the plan can differ)")
    out.print(f"iterations: {result.iterations}{note}")
    if cycle_time:
        from rearrange.export import waypoints

        out.print(f"cycle_time_s: {waypoints(result.plan).cycle_time_s:.2f}")
    if output is not None:
        result.plan.save(output)
        out.print(f"plan written to {output}")
    if plot is not None:
        from rearrange.plotting import render

        render(result.plan, plot)
        out.print(f"plot written to {plot}")


@app.command("validate")
@guarded
def validate_cmd(
    plan: Annotated[Path, typer.Argument(help="Plan file (rearrange-plan/1).")],
    scene: Annotated[
        Path | None, typer.Option(help="Check against this scene instead of the plan's own.")
    ] = None,
) -> None:
    """Check a plan; exit 0 when valid (printing its metrics), 1 with the failing step when not."""
    from rearrange.plans import Plan
    from rearrange.scene import Scene
    from rearrange.validation import validate

    p = Plan.load(plan)
    sc = Scene.load(scene) if scene is not None else None
    v = validate(p, sc)
    if not v.valid:
        _fail(f"invalid: {v.reason}", 1)
    m = v.metrics
    out.print("valid")
    out.print(f"path_length: {m.path_length:.2f}")
    out.print(f"actions: {m.actions}")
    out.print(f"buffer_moves: {m.buffer_moves}")


def _numbers(text: str, count: int, flag: str) -> tuple[float, ...]:
    """``"1,2"`` -> ``(1.0, 2.0)``: exactly ``count`` finite numbers, else bad input (``flag``)."""
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != count or not all(math.isfinite(v) for v in vals):
        raise InputError(flag, f"expected {count} comma-separated numbers, got {text!r}")
    return vals


@app.command("generate")
@guarded
def generate_cmd(
    objects: Annotated[int, typer.Option("--objects", "-n", help="Number of objects.")],
    density: Annotated[
        float, typer.Option("--density", "-d", help="Total footprint area / workspace area.")
    ],
    output: Annotated[Path, typer.Option("--output", "-o", help="Scene file to write.")],
    shape: Annotated[str, typer.Option(help=f"Object shape: {_one_of(SHAPES)}.")] = "circle",
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    width: Annotated[float, typer.Option(help="Workspace width.")] = 1000.0,
    height: Annotated[float, typer.Option(help="Workspace height.")] = 1000.0,
    classes: Annotated[int | None, typer.Option(
        help="Make objects of one shape interchangeable, in this many classes.")] = None,
    tray: Annotated[str | None, typer.Option(
        help="W,H: a buffer zone (tray) of this size beside the workspace.")] = None,
    tray_only: Annotated[bool, typer.Option(
        help="Buffers only in the tray (buffers_in_workspace false).")] = False,
    keep_out: Annotated[list[str] | None, typer.Option(
        help="XMIN,YMIN,XMAX,YMAX: a region no buffer may overlap (repeatable).")] = None,
) -> None:
    """Generate a random scene: independent start and goal arrangements at a target density;
    optionally with the variants of docs/variants.md."""
    from rearrange.generate import generate, with_variants

    # The generator checks its arguments (the one set of rules); errors name these options.
    _check_output(output, "--output", (".json",))
    sc = generate(objects, density, shape=shape, seed=seed, width=width, height=height)
    if classes is not None or tray is not None or keep_out or tray_only:
        sc = with_variants(sc, classes, _numbers(tray, 2, "--tray") if tray else None,
                           [_numbers(k, 4, "--keep-out") for k in keep_out or []], tray_only)
    sc.save(output)
    out.print(f"{sc.name}: {sc.n} objects, density {sc.density:.3f}, written to {output}")


@app.command("convert")
@guarded
def convert_cmd(
    files: Annotated[
        list[Path],
        typer.Argument(help=_FORMAT_HELP),
    ],
    output: Annotated[Path, typer.Option("--output", "-o", help="Scene file to write.")],
    shapes: Annotated[
        Path | None, typer.Option(help="Scene whose footprints (by id) the paper's tables use.")
    ] = None,
    name: Annotated[str | None, typer.Option(help="Name of the new scene.")] = None,
) -> None:
    """Import other formats (TRLB, heteTORO, the paper's tables) into a scene file."""
    from rearrange.formats import convert
    from rearrange.scene import Scene

    _check_output(output, "--output", (".json",))
    like = Scene.load(shapes) if shapes is not None else None
    sc = convert(files, shapes=like, name=name)
    sc.save(output)
    out.print(f"{sc.name}: {sc.n} objects, written to {output}")


@app.command("show")
@guarded
def show_cmd(
    file: Annotated[Path, typer.Argument(help="Scene or plan file.")],
    output: Annotated[
        Path, typer.Option("--output", "-o", help="PNG, SVG, GIF, MP4 or HTML file to write.")
    ],
) -> None:
    """Draw a scene or plan (.png, .svg), animate a plan (.gif, .mp4) or write a page that plays
    it step by step (.html, self-contained, works offline)."""
    from rearrange.plans import Plan

    _check_output(output, "--output", (".png", ".svg", ".gif", ".mp4", ".html"))
    kind = output.suffix.lower()
    if kind == ".mp4":
        from rearrange.plotting.animation import check_mp4

        check_mp4("--output")
    obj = _load_any(file)
    if kind == ".html":
        from rearrange.viewer import write_html

        write_html(obj, output)
    elif kind in (".gif", ".mp4"):
        if not isinstance(obj, Plan):
            raise InputError("--output", f"an animation needs a plan; {file} is a scene")
        from rearrange.plotting.animation import animate

        animate(obj, output)
    else:
        from rearrange.plotting import render

        render(obj, output)
    out.print(f"written to {output}")


@app.command("perceive")
@guarded
def perceive_cmd(
    start_image: Annotated[Path, typer.Argument(help="Top-down image of the start (PNG, JPEG).")],
    goal_image: Annotated[Path, typer.Argument(help="Top-down image of the goal, same camera.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Scene file to write.")],
    workspace: Annotated[
        str | None,
        typer.Option(help="XMIN,YMIN,XMAX,YMAX the images show (default: the image in px)."),
    ] = None,
    units: Annotated[str | None, typer.Option(help="Name of the length unit.")] = None,
    scale: Annotated[
        float | None,
        typer.Option(help="Calibration: scene units per pixel (workspace from 0,0)."),
    ] = None,
) -> None:
    """A scene from two top-down images: objects found, footprints fitted, start/goal matched.

    Ids are 1, 2, ... in reading order of the start image (top to bottom, then left to right).
    Warnings (one line each) go to stderr.
    """
    from rearrange.io import write_json
    from rearrange.perceive import load_image, perceive

    _check_output(output, "--output", (".json",))
    box: tuple[float, float, float, float] | None = None
    if workspace is not None:
        try:
            vals = [float(v) for v in workspace.split(",")]
        except ValueError:
            vals = []
        if len(vals) != 4 or not all(math.isfinite(v) for v in vals):
            raise InputError("--workspace", "must be four numbers XMIN,YMIN,XMAX,YMAX")
        if not (vals[0] < vals[2] and vals[1] < vals[3]):
            raise InputError("--workspace", "needs XMIN < XMAX and YMIN < YMAX")
        box = (vals[0], vals[1], vals[2], vals[3])
    if scale is not None:
        if box is not None:
            raise InputError("--scale", "give either --workspace or --scale, not both")
        if not (math.isfinite(scale) and scale > 0):
            raise InputError("--scale", "must be a positive number of units per pixel")
    a = load_image(start_image)
    b = load_image(goal_image)
    result = perceive(
        a,
        b,
        workspace=box,
        units=units,
        scale=scale,
        names=(str(start_image), str(goal_image)),
        scene_name=f"perceived-{start_image.stem}",
    )
    for line in result.warnings:
        err.print(f"warning: {line}", markup=False)
    doc = result.scene.to_dict()
    doc["x-perceive"] = {"start_image": str(start_image), "goal_image": str(goal_image)}
    write_json(output, doc)
    kinds = ", ".join(
        f"{sum(o.shape.type == k for o in result.scene.objects)} {k}"
        for k in ("rectangle", "circle", "ellipse", "polygon")
        if any(o.shape.type == k for o in result.scene.objects)
    )
    out.print(f"{result.scene.n} objects ({kinds}), written to {output}")


@app.command("planners")
def planners_cmd(
    params: Annotated[bool, typer.Option(
        "--params", help="Also list each planner's parameters: name = default (range).")] = False,
) -> None:
    """List the planners, one per line with a short description."""
    from rearrange import planners
    from rearrange.params import describe

    for name, spec in planners.PLANNERS.items():
        mark = " (default)" if name == planners.DEFAULT_PLANNER else ""
        out.print(f"{name}: {spec.description}{mark}", markup=False)
        if params:
            for line in describe(spec.params):
                out.print(f"    {line}", markup=False)


@app.command("experiment")
@guarded
def experiment_cmd(
    name: Annotated[str, typer.Argument(help=_EXPERIMENT_HELP)],
    output: Annotated[
        Path, typer.Option("--output", "-o", help="Folder for figures, CSV and summary.")
    ],
    runs: Annotated[
        int | None, typer.Option(help="Runs per setting (default: the paper's).")
    ] = None,
    iterations: Annotated[
        int | None, typer.Option(help="GA iterations (default: the paper's 300).")
    ] = None,
    seed: Annotated[int, typer.Option(help="Base seed.")] = 0,
    workers: Annotated[int, typer.Option(help="Worker processes.")] = 1,
    scheduler: Annotated[str | None, typer.Option(help="Dask scheduler, tcp://HOST:PORT.")] = None,
) -> None:
    """Run one of the paper's experiments (figures, data and a summary into a folder)."""
    from rearrange.experiments.paper import run_experiment

    _check_common(runs, iterations, workers, scheduler, output)
    from rearrange.experiments.runner import folder_lock

    with folder_lock(output):  # one sweep per folder: a second one is refused (exit 2)
        summary = run_experiment(
            name,
            output,
            runs=runs,
            iterations=iterations,
            seed=seed,
            workers=workers,
            scheduler=scheduler,
            progress=err.is_terminal,
        )
    out.print(Path(summary).read_text(encoding="utf-8"), markup=False)


def _check_common(
    runs: int | None, iterations: int | None, workers: int, scheduler: str | None, output: Path
) -> None:
    if runs is not None and runs < 1:
        raise InputError("--runs", "must be >= 1")
    if iterations is not None and iterations < 0:
        raise InputError("--iterations", "must be >= 0")
    if workers < 1:
        raise InputError("--workers", "must be >= 1")
    if scheduler is not None and not scheduler.startswith(("tcp://", "tls://")):
        raise InputError("--scheduler", "must look like tcp://HOST:PORT")
    if output.exists() and not output.is_dir():
        raise InputError("--output", f"{output} exists and is not a folder")


@app.command("bench")
@guarded
def bench_cmd(
    suite: Annotated[str, typer.Option(help=_SUITE_HELP)],
    planners_: Annotated[str, typer.Option(
        "--planners", help=f"Comma-separated planner names: {_one_of(_planners.PLANNERS)}.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for tables and plots.")],
    time_limit: Annotated[
        float, typer.Option("--time-limit", "-t", help="Seconds per planner run.")
    ] = 10.0,
    runs: Annotated[int, typer.Option(help="Instances per suite cell.")] = 10,
    seed: Annotated[int, typer.Option(help="Base seed.")] = 0,
    workers: Annotated[int, typer.Option(help="Worker processes.")] = 1,
    scheduler: Annotated[str | None, typer.Option(help="Dask scheduler, tcp://HOST:PORT.")] = None,
) -> None:
    """Benchmark planners on a suite: Markdown and CSV tables and box plots into a folder."""
    from rearrange.experiments.bench import run_bench

    names = [p.strip() for p in planners_.split(",") if p.strip()]
    if not names:
        raise InputError("--planners", "name at least one planner")
    for n in names:
        _check_planner(n, "--planners")
    _check_time_limit(time_limit)
    _check_common(runs, None, workers, scheduler, output)
    from rearrange.experiments.runner import folder_lock

    with folder_lock(output):  # one sweep per folder: a second one is refused (exit 2)
        report = run_bench(
            suite,
            names,
            output,
            time_limit=time_limit,
            runs=runs,
            workers=workers,
            scheduler=scheduler,
            seed=seed,
            progress=err.is_terminal,
        )
    summary = Path(output) / "summary.md"
    if summary.exists():
        out.print(summary.read_text(encoding="utf-8"), markup=False)
    else:
        out.print(str(report), markup=False)
    if not report.ok:
        # An invalid plan, a planner error or an instance that could not be built.
        bad = [
            f"{r.get('key')}: {r.get('status')} {r.get('message', '')}".strip()
            for r in report.failures
        ]
        bad += [f"{i.get('name')}: {i['error']}" for i in report.instances if i.get("error")]
        _fail(["rearrange: bench found problems:", *("  " + b for b in bad[:20])], 1)


# Options shared by `export` and `simulate` (one definition each).
_Scale = Annotated[
    float | None,
    typer.Option(help="Metres per scene unit (default: from the scene's units; else 0.001)."),
]
_Approach = Annotated[float, typer.Option(help="Approach height above the object's top, metres.")]
_Travel = Annotated[
    float | None,
    typer.Option(help="Transfer height above the table, metres (default: tallest object "
                      "+ carried object + 0.02)."),
]
_Height = Annotated[
    float | None, typer.Option(help="Height of every object without x-height, metres.")
]
_Heights = Annotated[
    Path | None,
    typer.Option(help="JSON file mapping object id to height (metres), or a scene file "
                      "whose objects carry x-height."),
]
_Vmax = Annotated[float, typer.Option(help="Tool speed limit, m/s.")]
_Amax = Annotated[float, typer.Option(help="Tool acceleration limit, m/s^2.")]


@app.command("export")
@guarded
def export_cmd(
    plan: Annotated[Path, typer.Argument(help="Plan file (rearrange-plan/1).")],
    output: Annotated[
        Path, typer.Option("--output", "-o", help="Waypoints file to write: .json or .csv.")
    ],
    scale: _Scale = None,
    origin: Annotated[
        str, typer.Option(help="Plane origin in the robot base frame, X,Y,Z metres.")
    ] = "0,0,0",
    yaw: Annotated[float, typer.Option(help="Yaw of the plane in the base frame, degrees.")] = 0.0,
    approach: _Approach = 0.03,
    travel: _Travel = None,
    height: _Height = None,
    heights: _Heights = None,
    vmax: _Vmax = 0.5,
    amax: _Amax = 2.0,
) -> None:
    """Export a plan as robot waypoints (rearrange-waypoints/1): eight stages per action."""
    from rearrange import export

    _check_output(output, "--output", (".json", ".csv"))
    _check_positive(approach=approach, travel=travel, vmax=vmax, amax=amax)
    if height is not None and heights is not None:
        raise InputError("--height", "give --height or --heights, not both")
    frame, table, default = _robot_setup(plan, scale, origin, yaw, height, heights)
    p = _load_plan(plan)
    wp = export.waypoints(
        p, frame, table, approach=approach, travel=travel, vmax=vmax, amax=amax,
        default_height=default,
    )
    wp.save(output)
    out.print(f"{len(wp.actions)} actions, {8 * len(wp.actions)} waypoints, "
              f"cycle time {wp.cycle_time_s:.2f} s, written to {output}")


def _check_positive(**values: float | None) -> None:
    for name, v in values.items():
        if v is not None and not (v > 0 and math.isfinite(v)):
            raise InputError(f"--{name.replace('_', '-')}", "must be a positive number")


def _load_plan(path: Path) -> Any:
    from rearrange.plans import Plan

    return Plan.load(path)


def _robot_setup(
    plan: Path, scale: float | None, origin: str, yaw: float, height: float | None,
    heights: Path | None,
) -> tuple[Any, dict[str, float], float]:
    """Frame, per-object heights (metres) and the default height for export and simulate."""
    from rearrange import export
    from rearrange.io import read_json

    raw = read_json(plan)
    units = raw.get("scene", {}).get("units") if isinstance(raw, dict) else None
    _check_positive(scale=scale, height=height)
    if not math.isfinite(yaw):
        raise InputError("--yaw", "must be a finite number of degrees")
    kw: dict[str, Any] = {"origin": export.parse_origin(origin), "yaw": yaw}
    if scale is not None:
        kw["scale"] = scale
    frame = export.Frame.for_units(units if isinstance(units, str) else None, **kw)
    try:
        table = export.scene_heights(raw, frame.scale)
    except InputError as exc:
        raise exc.with_source(str(plan)) from None
    if heights is not None:
        extra = export.load_heights(heights, frame.scale)
        objs = raw.get("scene", {}).get("objects", []) if isinstance(raw, dict) else []
        known = {str(o.get("id")) for o in objs if isinstance(o, dict)}
        for k in extra:
            if k not in known:
                raise InputError(k, "no object with this id in the plan's scene", str(heights))
        table.update(extra)
    return frame, table, height if height is not None else export.DEFAULT_HEIGHT


@app.command("simulate")
@guarded
def simulate_cmd(
    plan: Annotated[Path, typer.Argument(help="Plan file (rearrange-plan/1).")],
    robot: Annotated[
        str, typer.Option(help="scara, gantry, or an MJCF file of your own arm (with --site).")
    ] = "scara",
    site: Annotated[
        str | None, typer.Option(help="Tool site of a user's MJCF arm (z out of the tool).")
    ] = None,
    base: Annotated[
        str | None,
        typer.Option(help="Base of a user's arm in the plane scaled to metres: X,Y,Z,YAW "
                          "(metres, degrees); default: in front of the workspace, facing +y."),
    ] = None,
    video: Annotated[
        Path | None, typer.Option(help="Write a video (top-down and oblique): .mp4 or .gif.")
    ] = None,
    report: Annotated[
        Path | None, typer.Option(help="Write the replay report (JSON) here.")
    ] = None,
    scale: _Scale = None,
    approach: _Approach = 0.03,
    travel: _Travel = None,
    height: _Height = None,
    heights: _Heights = None,
    vmax: _Vmax = 0.5,
    amax: _Amax = 2.0,
    reach: Annotated[
        float | None,
        typer.Option(help="Size the arm by this reach (metres; SCARA l1 + l2, gantry travel) "
                          "instead of fitting it to the workspace."),
    ] = None,
) -> None:
    """Replay a plan with a robot arm in MuJoCo (extra `physics`); exit 1 naming the first
    failing step (unreachable, missed, collision, knocked, slipped, final pose error)."""
    _check_output(video, "--video", (".mp4", ".gif"))
    _check_output(report, "--report", (".json",))
    _check_positive(approach=approach, travel=travel, vmax=vmax, amax=amax, reach=reach)
    if height is not None and heights is not None:
        raise InputError("--height", "give --height or --heights, not both")
    user = robot.lower().endswith(".xml")
    if robot not in ("scara", "gantry") and not user:
        raise InputError("--robot", f"unknown robot {robot!r} (known: scara, gantry, or an "
                                    "MJCF .xml file with --site)")
    if user and not site:
        raise InputError("--site", "a user's MJCF arm needs its tool site (--site NAME)")
    if user and reach is not None:
        raise InputError("--reach", "sizes the project's own arms only (scara, gantry)")
    if not user and (site is not None or base is not None):
        raise InputError("--site" if site is not None else "--base",
                         "only meaningful with --robot FILE.xml")
    base_pose = None
    if base is not None:
        try:
            bx, by, bz, byaw = (float(v) for v in base.split(","))
        except ValueError:
            raise InputError("--base", f"expected X,Y,Z,YAW (metres, degrees), got {base!r}"
                             ) from None
        if not all(math.isfinite(v) for v in (bx, by, bz, byaw)):
            raise InputError("--base", "must be finite numbers")
        base_pose = (bx, by, bz, math.radians(byaw))
    frame, table, default = _robot_setup(plan, scale, "0,0,0", 0.0, height, heights)
    p = _load_plan(plan)
    try:
        from rearrange.physics import simulate
        from rearrange.physics.video import Recorder, check_gl

        # After rearrange.physics (which picks MUJOCO_GL=egl unless set), so that a bad
        # MUJOCO_GL is one line here, not a traceback mid-replay.
        importlib.import_module("mujoco")
    except ImportError as exc:
        raise InputError("simulate", f"needs the physics extra: pip install "
                                     f"'rearrange[physics]' ({exc})") from None
    except RuntimeError as exc:  # mujoco refuses its MUJOCO_GL when imported
        raise InputError("MUJOCO_GL", str(exc)) from None
    if user:
        try:
            import mink  # noqa: F401
        except ImportError as exc:
            raise InputError("--robot", f"a user's arm needs mink (extra physics): {exc}"
                             ) from None
    rec = None
    if video is not None:
        try:
            check_gl()
        except RuntimeError as exc:
            raise InputError("--video", "needs offscreen OpenGL (Debian: apt-get install libegl1 "
                                        f"libegl-mesa0 libgl1-mesa-dri libgbm1): {exc}") from None
        w = p.scene.workspace
        s = frame.scale
        rec = Recorder(video, focus=(w.xmin * s, w.ymin * s, w.xmax * s, w.ymax * s))
    try:
        rep = simulate(p, robot=robot, scale=frame.scale, heights=table, default_height=default,
                       approach=approach, travel=travel, vmax=vmax, amax=amax, reach=reach,
                       site=site, base=base_pose, on_frame=rec)
    except BaseException:
        if rec is not None:
            rec.discard()
        raise
    if rec is not None:
        rec.close()
    d = rep.to_dict()
    out.print(f"{rep.robot}: {rep.actions_done}/{rep.actions} actions, "
              f"max final error {d['max_final_error']:.4g} units, "
              f"max disturbance {d['max_disturbance']['value']:.4g} units")
    out.print(f"simulated {rep.sim_time_s:.2f} s in {rep.wall_time_s:.2f} s "
              f"(real-time factor {rep.real_time_factor:.1f}, physics step "
              f"{rep.timestep_s * 1000:g} ms, control {1 / rep.control_dt_s:g} Hz)")
    if report is not None:
        from rearrange.io import write_json

        write_json(report, d)
        out.print(f"report written to {report}")
    if video is not None:
        out.print(f"video written to {video}")
    if rep.failure is not None:
        _fail(f"failed: {rep.failure}", 1)
    out.print("ok: every action executed, every object at its goal, nothing knocked")


def main() -> None:
    """Console-script entry point."""
    # A name that is not valid Unicode (a lone surrogate from a file name's undecodable bytes)
    # is printed escaped, never a traceback.
    for stream in (sys.stdout, sys.stderr):
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")
    app()


if __name__ == "__main__":
    main()
