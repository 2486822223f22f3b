"""The ``rearrange`` command line: thin, it parses, calls the library and prints.

Exit codes (contract): 0 success; 1 no valid plan / invalid plan; 2 bad input or usage. Bad input
is one line on stderr naming the file and the field; nothing is written then.
"""

from __future__ import annotations

import functools
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console
from rich.table import Table

from rearrange.errors import InputError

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


def _fail(message: str, code: int = 2) -> None:
    err.print(message, markup=False)
    raise typer.Exit(code)


def guarded(fn: F) -> F:
    """Turn :class:`InputError` into one stderr line and exit code 2."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except InputError as exc:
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
    from rearrange.plan import Plan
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
    enough for it, the proven path bound for as many actions (:mod:`rearrange.path_bound`)."""
    from rearrange.metrics import lower_bounds, plan_metrics
    from rearrange.path_bound import path_bound

    bound = known_bound if isinstance(known_bound, int) else lower_bounds(
        scene, time_limit=1.0).action_bound
    out.print(f"action_bound: {bound}")
    pb = path_bound(scene, actions=len(plan.actions))
    if pb is not None:
        length = plan_metrics(plan).path_length
        above = 100.0 * (length / pb.value - 1.0) if pb.value > 0 else 0.0
        out.print(f"path_bound: {pb.value:.2f} (no plan of at most {pb.actions} actions is "
                  f"shorter; this one is {above:.1f} % longer)")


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
            help="Planner name (see `rearrange planners`); default: the strongest.",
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
        str | None, typer.Option(help="Planner parameters as JSON, e.g. '{\"p_mutation\": 0.2}'.")
    ] = None,
    output: Annotated[
        Path | None, typer.Option("--output", "-o", help="Write the plan (JSON) here.")
    ] = None,
    plot: Annotated[Path | None, typer.Option(help="Draw the plan to this PNG file.")] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print only the metrics.")] = False,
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
        _fail(
            f"rearrange: no plan found by {name} ({result.status.value}): "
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
    out.print(f"iterations: {result.iterations}{note}")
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
    from rearrange.plan import Plan
    from rearrange.scene import Scene
    from rearrange.validate import validate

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


@app.command("generate")
@guarded
def generate_cmd(
    objects: Annotated[int, typer.Option("--objects", "-n", help="Number of objects.")],
    density: Annotated[
        float, typer.Option("--density", "-d", help="Total footprint area / workspace area.")
    ],
    output: Annotated[Path, typer.Option("--output", "-o", help="Scene file to write.")],
    shape: Annotated[
        str, typer.Option(help="rectangle, circle, ellipse, polygon or mixed.")
    ] = "circle",
    seed: Annotated[int, typer.Option(help="Random seed.")] = 0,
    width: Annotated[float, typer.Option(help="Workspace width.")] = 1000.0,
    height: Annotated[float, typer.Option(help="Workspace height.")] = 1000.0,
) -> None:
    """Generate a random scene: independent start and goal arrangements at a target density."""
    from rearrange.generate import SHAPES, generate

    if objects < 1 or objects > 100_000:
        raise InputError("--objects", "must be between 1 and 100000")
    if not (0 < density < 1) or not math.isfinite(density):
        raise InputError("--density", "must be between 0 and 1")
    if shape not in SHAPES:
        raise InputError("--shape", f"unknown shape {shape!r} (known: {', '.join(SHAPES)})")
    for opt, v in (("--width", width), ("--height", height)):
        if not (v > 0 and math.isfinite(v)):
            raise InputError(opt, "must be a positive number")
    _check_output(output, "--output", (".json",))
    sc = generate(objects, density, shape=shape, seed=seed, width=width, height=height)
    sc.save(output)
    out.print(f"{sc.name}: {sc.n} objects, density {sc.density:.3f}, written to {output}")


@app.command("convert")
@guarded
def convert_cmd(
    files: Annotated[
        list[Path],
        typer.Argument(
            help="Foreign files: a TRLB start and goal pair, a heteTORO instance, or paper tables."
        ),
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
    output: Annotated[Path, typer.Option("--output", "-o", help="PNG file to write.")],
) -> None:
    """Draw a scene (start solid, goal dashed) or a plan (numbered moves) to a PNG."""
    _check_output(output, "--output", (".png",))
    obj = _load_any(file)
    from rearrange.plotting import render

    render(obj, output)
    out.print(f"written to {output}")


@app.command("planners")
def planners_cmd() -> None:
    """List the planners, one per line with a short description."""
    from rearrange import planners

    for name, spec in planners.PLANNERS.items():
        mark = " (default)" if name == planners.DEFAULT_PLANNER else ""
        out.print(f"{name}: {spec.description}{mark}", markup=False)


@app.command("experiment")
@guarded
def experiment_cmd(
    name: Annotated[str, typer.Argument(help="constructive, convergence, compare or best.")],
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
    from rearrange.experiments.paper import EXPERIMENTS, run_experiment

    if name not in EXPERIMENTS:
        raise InputError("NAME", f"unknown experiment {name!r} (known: {', '.join(EXPERIMENTS)})")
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
    suite: Annotated[
        str, typer.Option(help="trlb, rectangles, mixed, paper, smoke, dir:PATH or trlb:PATH.")
    ],
    planners_: Annotated[str, typer.Option("--planners", help="Comma-separated planner names.")],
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
        _fail("rearrange: bench found problems:\n  " + "\n  ".join(bad[:20]), 1)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
