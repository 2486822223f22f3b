"""One runner for experiments, sweeps and benchmarks: tasks in, one JSON line per finished task out.

:func:`run_task` runs one frozen, picklable :class:`Task` and returns its record (every plan
validated); :func:`run_tasks` sends tasks to an Executor (inline, a process pool, a Dask
cluster) and appends each record to ``results.jsonl``, so a rerun resumes. Details:
``docs/benchmarks.md`` ("Resuming, parallel runs and clusters").
One sweep at a time per folder: :func:`folder_lock` holds an ``flock`` on ``.rearrange.lock``
(the kernel drops it when its holder dies), so a second sweep into the same folder is refused.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import itertools
import json
import logging
import math
import os
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import IO, Any, Protocol, TypeVar

from rearrange.errors import InputError

log = logging.getLogger(__name__)

#: File name of the runner's records inside the output folder.
RESULTS = "results.jsonl"
#: File name of the folder's lock (see :func:`folder_lock`).
LOCK = ".rearrange.lock"

#: A run counts as over its time limit past ``OVER_TIME_FACTOR * limit + OVER_TIME_GRACE`` s:
#: planners check the clock once per iteration, so a small overshoot is expected, a large one is
#: a planner that does not honour its budget (and makes time comparisons unfair).
OVER_TIME_FACTOR = 1.1
OVER_TIME_GRACE = 0.5

#: Tasks submitted per worker at a time: enough to keep workers busy, few enough that an
#: interrupted run has little in flight and large scenes are not all pickled up front.
WINDOW_PER_WORKER = 2


@dataclass(frozen=True)
class Task:
    """One planner run: picklable, so it can travel to a process pool or a Dask worker.

    ``key`` is unique within a sweep and is what resuming matches on. ``scene`` is the scene JSON
    (:meth:`Scene.to_dict`). ``meta`` carries grouping facts (suite cell, P(c), P(m), ...) into the
    record untouched. ``bounds`` may hold precomputed lower bounds (``action_bound``,
    ``direct_path``, optionally ``fvs_optimal``) so that several planners on one instance share
    them; without it ``direct_path`` is computed (cheap) and ``action_bound`` too when
    ``bound_time`` is not None (:func:`rearrange.bounds.lower_bounds` with that time limit: a
    proven lower bound even when the feedback vertex set is not solved to optimality).
    With ``keep_plan`` the record carries the plan JSON.
    """

    key: str
    scene: dict[str, Any]
    planner: str
    seed: int = 0
    time_limit: float | None = 10.0
    iterations: int | None = None
    params: dict[str, Any] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    bounds: dict[str, Any] | None = None
    bound_time: float | None = 1.0
    keep_plan: bool = False


class Keyed(Protocol):
    """Anything :func:`run_tasks` can schedule: it has a unique ``key``."""

    @property
    def key(self) -> str:
        """Unique name of the task within a sweep."""
        ...


T = TypeVar("T", bound=Keyed)


# ---- JSON-able data ---------------------------------------------------------------------------
class _Drop:
    """Marks a value JSON cannot hold; containers leave it out."""


_DROP = _Drop()


def _plain(x: Any) -> Any:
    if x is None or isinstance(x, bool | str):
        return x
    if isinstance(x, Enum):
        return _plain(x.value)
    if isinstance(x, int):
        return int(x)
    if isinstance(x, float):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, dict):
        out = {}
        for k, v in x.items():
            pv = _plain(v)
            if pv is not _DROP and isinstance(k, str | int | float | bool):
                out[str(k)] = pv
        return out
    if isinstance(x, list | tuple):
        return [pv for pv in map(_plain, x) if pv is not _DROP]
    if isinstance(x, set | frozenset):
        try:
            items = sorted(x)
        except TypeError:
            items = sorted(x, key=repr)
        return _plain(items)
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return _plain(dataclasses.asdict(x))
    # numpy scalars and arrays, pydantic models: duck-typed so numpy/pydantic stay optional here.
    if hasattr(x, "model_dump"):
        return _plain(x.model_dump(mode="json"))
    if hasattr(x, "tolist"):
        return _plain(x.tolist())
    return _DROP


def jsonable(x: Any) -> Any:
    """``x`` as plain JSON data: tuples and sets become lists, enums their values, numpy values
    Python numbers, non-finite floats None; values JSON cannot hold (functions, geometries) are
    left out of their container (a top-level one becomes None)."""
    out = _plain(x)
    return None if out is _DROP else out


def _ratio(value: float | None, bound: float | None) -> float | None:
    """``value / bound``; 1.0 when both are 0 (the bound is met), None when undefined."""
    if value is None or bound is None:
        return None
    if bound > 0:
        return value / bound
    return 1.0 if value == 0 else None


# ---- one task ---------------------------------------------------------------------------------
_METRIC_KEYS = ("actions", "buffer_moves", "path_length", "loaded_path", "empty_path",
                "actions_ratio", "path_ratio", "loaded_ratio", "path_bound", "path_gap")


def run_task(task: Task) -> dict[str, Any]:
    """Run one task and return its record (JSON-able).

    Keys: ``key, meta, planner, seed, time_limit, iterations, params``; scene facts ``n,
    n_misplaced, density, direct_path, action_bound, fvs_optimal``; the outcome ``status`` (the
    planner's :class:`~rearrange.result.Status` value, ``"internal error"`` when it raised),
    ``valid`` (the validator's verdict on the plan: True, False, or None without a plan),
    ``solved`` (a plan exists *and* is valid), ``error`` (why the plan is invalid, or the
    exception), ``message`` (the planner's); metrics ``actions, buffer_moves, path_length,
    loaded_path, empty_path`` and the ratios ``actions_ratio = actions / action_bound``,
    ``path_ratio = path_length / direct_path``,
    ``loaded_ratio = loaded_path / direct_path`` (None unless solved); with ``task.bounds``
    (benchmarks) also ``path_bound``, the proven lower bound on the path of any plan with as
    many actions (:func:`rearrange.bounds.path.path_bound`; None when it proves nothing),
    and ``path_gap = path_length / path_bound``; ``time_s`` (planning time
    measured by :func:`rearrange.plan`), ``over_time`` (well past the time limit, see
    :data:`OVER_TIME_FACTOR`), ``iterations_done``, ``stats`` (the Result's
    per-iteration list), ``info`` (the JSON-able parts of Result.info) and ``plan`` (the plan JSON,
    only with ``task.keep_plan``).

    Any exception of the planner becomes an ``"internal error"`` record, so one bad run never
    stops a sweep.
    """
    from rearrange.api import plan
    from rearrange.bounds import lower_bounds
    from rearrange.metrics import direct_path
    from rearrange.scene import Scene
    from rearrange.validation import validate

    rec: dict[str, Any] = {
        "key": task.key, "meta": task.meta, "planner": task.planner, "seed": task.seed,
        "time_limit": task.time_limit, "iterations": task.iterations, "params": task.params,
        "n": None, "n_misplaced": None, "density": None, "direct_path": None,
        "action_bound": None, "fvs_optimal": None,
        "status": "internal error", "solved": False, "valid": None, "error": "", "message": "",
        **dict.fromkeys(_METRIC_KEYS),
        "time_s": None, "over_time": False, "iterations_done": 0, "stats": [], "info": {},
    }
    try:
        scene = Scene.from_dict(task.scene)
        rec.update(n=scene.n, n_misplaced=int(scene.misplaced.sum()), density=scene.density)
        if task.bounds is not None:
            given = task.bounds.get("direct_path")
            rec["direct_path"] = direct_path(scene) if given is None else given
            rec["action_bound"] = task.bounds.get("action_bound")
            rec["fvs_optimal"] = task.bounds.get("fvs_optimal")
        elif task.bound_time is not None:
            b = lower_bounds(scene, time_limit=task.bound_time)
            rec.update(direct_path=b.direct_path, action_bound=b.action_bound,
                       fvs_optimal=b.fvs.optimal)
        else:
            rec["direct_path"] = direct_path(scene)
        result = plan(scene, planner=task.planner, seed=task.seed, time_limit=task.time_limit,
                      iterations=task.iterations, params=task.params or None)
    except Exception as exc:  # a planner bug must not end the sweep: it is recorded instead
        rec["error"] = f"{type(exc).__name__}: {exc}"
        return jsonable(rec)
    rec.update(status=result.status.value, time_s=result.runtime,
               iterations_done=result.iterations, message=result.message,
               stats=result.stats, info=result.info)
    if task.time_limit is not None:
        rec["over_time"] = result.runtime > OVER_TIME_FACTOR * task.time_limit + OVER_TIME_GRACE
    if result.plan is not None and result.status.solved:
        check = validate(result.plan, scene)
        rec["valid"] = check.valid
        if not check.valid:
            rec["error"] = f"invalid plan: {check.reason}"
        else:
            m = check.metrics
            rec.update(solved=True, actions=m.actions, buffer_moves=m.buffer_moves,
                       path_length=m.path_length, loaded_path=m.loaded_path,
                       empty_path=m.empty_path,
                       actions_ratio=_ratio(m.actions, rec["action_bound"]),
                       path_ratio=_ratio(m.path_length, rec["direct_path"]),
                       loaded_ratio=_ratio(m.loaded_path, rec["direct_path"]))
            if task.bounds is not None:
                from rearrange.bounds.path import path_bound

                pb = path_bound(scene, actions=m.actions)
                if pb is not None:
                    rec.update(path_bound=pb.value, path_gap=_ratio(m.path_length, pb.value))
        if task.keep_plan:
            rec["plan"] = result.plan.to_dict()
    return jsonable(rec)


def failed_run(rec: dict[str, Any]) -> bool:
    """A record whose plan failed validation or whose planner raised or reported a bug."""
    return rec.get("valid") is False or rec.get("status") == "internal error"


def upgrade(rec: dict[str, Any]) -> dict[str, Any]:
    """A record of an earlier version in today's terms: ``status`` was overwritten with
    ``"invalid"`` (a plan that failed validation) or ``"error"`` (the planner raised), and
    ``valid`` was False without a plan."""
    from rearrange.result import Status

    status = rec.get("status")
    if status == "invalid":
        rec["status"] = "feasible"
        rec["valid"] = False
    elif isinstance(status, str):
        with contextlib.suppress(ValueError):
            rec["status"] = Status.parse(status).value
        if rec.get("valid") is False and rec["status"] not in ("optimal", "feasible"):
            rec["valid"] = None
    return rec


# ---- the results file -------------------------------------------------------------------------
def _parse(line: bytes) -> dict[str, Any] | None:
    try:
        rec = json.loads(line)
    except (ValueError, UnicodeDecodeError):
        return None
    return upgrade(rec) if isinstance(rec, dict) and isinstance(rec.get("key"), str) else None


def read_records(path: str | Path) -> dict[str, dict[str, Any]]:
    """The records of a results file by key (the last one wins); unreadable lines are skipped."""
    p = Path(path)
    if not p.exists():
        return {}
    out: dict[str, dict[str, Any]] = {}
    lines = p.read_bytes().splitlines(keepends=True)
    for no, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        rec = _parse(line)
        if rec is None:
            if no < len(lines) or line.endswith(b"\n"):
                log.warning("%s: line %d is not a record; ignored", p, no)
            continue
        out[rec["key"]] = rec
    return out


def _repair_tail(path: Path) -> None:
    """Make the file end with a newline: trim a partial last line (a kill mid-write), or close a
    complete one, so that appended lines never glue onto it."""
    if not path.exists():
        return
    data = path.read_bytes()
    if not data or data.endswith(b"\n"):
        return
    cut = data.rfind(b"\n") + 1
    with path.open("r+b") as fh:
        if _parse(data[cut:]) is not None:
            fh.seek(0, os.SEEK_END)
            fh.write(b"\n")
        else:
            log.warning("%s: dropping a truncated last line", path)
            fh.truncate(cut)
        fh.flush()
        os.fsync(fh.fileno())


class _Log:
    """Appends one JSON line per record, flushed and fsynced (the parent process only)."""

    def __init__(self, path: Path):
        _repair_tail(path)
        self._fh: IO[bytes] = path.open("ab")

    def append(self, rec: dict[str, Any]) -> dict[str, Any]:
        line = json.dumps(jsonable(rec), allow_nan=False, separators=(",", ":")).encode() + b"\n"
        self._fh.write(line)
        self._fh.flush()
        os.fsync(self._fh.fileno())
        return json.loads(line)

    def close(self) -> None:
        self._fh.close()


# ---- one sweep per folder ---------------------------------------------------------------------
_HELD: dict[str, tuple[int, int]] = {}  # resolved lock path -> (fd, depth), in this process


def _holder(path: Path) -> str:
    try:
        text = path.read_text(encoding="utf-8", errors="replace").strip()
    except OSError:
        return "another process"
    pid = text.split()[0] if text else ""
    return f"PID {pid}" if pid.isdigit() else "another process"


@contextlib.contextmanager
def folder_lock(out_dir: str | Path) -> Iterator[Path]:
    """Hold the exclusive lock of ``out_dir`` for a ``with`` (re-entrant within one process).

    :class:`InputError` on ``--output`` when another live process holds it. The lock file stays
    behind after the run (holding only the last PID; never unlinked while others may open it);
    it is never a reason to refuse by itself. A folder this call created and nothing else wrote
    to is removed again.
    """
    import fcntl

    out = Path(out_dir)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK
    key = str(path.resolve())
    if key in _HELD:
        fd, depth = _HELD[key]
        _HELD[key] = (fd, depth + 1)
        try:
            yield path
        finally:
            fd, depth = _HELD[key]
            _HELD[key] = (fd, depth - 1)
        return
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise InputError("--output", f"{out} is in use by another run ({_holder(path)}, lock "
                         f"{path}): wait for it to finish, or use another folder") from None
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()} {os.uname().nodename}\n".encode())
        _HELD[key] = (fd, 1)
        yield path
    finally:
        _HELD.pop(key, None)
        if created and [p.name for p in out.iterdir()] == [LOCK]:
            # A run that failed before writing anything leaves no folder behind.
            path.unlink(missing_ok=True)
            with contextlib.suppress(OSError):
                out.rmdir()
        os.close(fd)  # closing the descriptor releases the lock


# ---- executors --------------------------------------------------------------------------------
#: Seconds to wait for a Dask scheduler to answer.
CONNECT_TIMEOUT = 30.0


def _client(address: str, timeout: float) -> Any:
    try:
        from distributed import Client
    except ImportError:
        raise InputError("scheduler", "needs Dask: pip install 'rearrange[dask]'") from None
    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError("scheduler",
                         f"cannot reach the Dask scheduler {address}: {exc}") from None


def check_scheduler(address: str, timeout: float = CONNECT_TIMEOUT) -> int:
    """Connect to the Dask scheduler at ``address`` and return its workers' thread count.

    :class:`InputError` on ``--scheduler`` when Dask is missing or the scheduler does not answer
    within ``timeout`` seconds: callers check before they write anything.
    """
    client = _client(address, timeout)
    try:
        return int(sum(client.nthreads().values()))
    finally:
        client.close()


def _dask_executor(address: str) -> tuple[cf.Executor, Callable[[], None], int]:
    """An executor on the Dask cluster at ``address``, its closer and the cluster's thread count."""
    client = _client(address, CONNECT_TIMEOUT)
    threads = sum(client.nthreads().values())
    # pure=False: every task is distinct work; hashing large scene dicts for dedup is wasted time.
    return client.get_executor(pure=False), client.close, max(1, threads)


@contextlib.contextmanager
def _executor(
    workers: int, scheduler: str | None, executor: cf.Executor | None
) -> Iterator[tuple[cf.Executor | None, int]]:
    """The executor to use (None: inline) and how many tasks to keep in flight."""
    if executor is not None:
        yield executor, max(1, workers) * WINDOW_PER_WORKER
        return
    if scheduler is not None:
        ex, close, threads = _dask_executor(scheduler)
        try:
            yield ex, threads * WINDOW_PER_WORKER
        finally:
            close()
        return
    if workers <= 1:
        yield None, 1
        return
    pool = cf.ProcessPoolExecutor(max_workers=workers)
    try:
        yield pool, workers * WINDOW_PER_WORKER
    except BaseException:
        # Do not wait for queued tasks after an interrupt; running ones end with their budget.
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _stream(
    tasks: Sequence[T], fn: Callable[[T], dict[str, Any]], executor: cf.Executor | None,
    window: int,
) -> Iterator[tuple[int, dict[str, Any]]]:
    """``(index into tasks, record)`` as tasks finish, with at most ``window`` in flight."""
    if executor is None:
        for i, t in enumerate(tasks):
            yield i, fn(t)
        return
    todo = iter(enumerate(tasks))
    pending: dict[cf.Future[dict[str, Any]], int] = {}

    def refill() -> None:
        for i, t in itertools.islice(todo, window - len(pending)):
            pending[executor.submit(fn, t)] = i

    try:
        refill()
        while pending:
            finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for fut in sorted(finished, key=pending.__getitem__):
                i = pending.pop(fut)
                yield i, fut.result()
            refill()
    finally:
        for fut in pending:
            fut.cancel()


def _progress_bar(enabled: bool, total: int, done: int, label: str) -> Any:
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    console = Console(stderr=True)
    # No refresh thread (refreshed on each finished task): a process pool forks while the bar
    # is shown, and a fork must not copy a thread that may hold the console's lock.
    bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TimeElapsedColumn(), TimeRemainingColumn(), console=console,
                   auto_refresh=False, disable=not (enabled and console.is_terminal))
    bar.add_task(label, total=total, completed=done)
    return bar


def run_tasks(
    tasks: Sequence[T],
    out_dir: str | Path,
    workers: int = 1,
    scheduler: str | None = None,
    progress: bool = True,
    fn: Callable[[T], dict[str, Any]] = run_task,  # type: ignore[assignment]
    *,
    executor: cf.Executor | None = None,
    filename: str = RESULTS,
    label: str = "tasks",
) -> list[dict[str, Any]]:
    """Run ``fn`` on every task not already recorded in ``out_dir/filename``; records in task order.

    ``workers == 1`` runs inline; more starts a process pool; ``scheduler`` (a Dask scheduler
    address such as ``"tcp://127.0.0.1:8786"``) uses that cluster; ``executor`` uses the given one
    (left open). Each finished task is appended to the file at once, by this process only. A
    record's ``key`` is always its task's key. An exception escaping ``fn`` stops the run (the
    tasks already finished stay recorded; rerun to resume). Task keys must be unique.
    """
    keys = [t.key for t in tasks]
    dups = [k for k, c in Counter(keys).items() if c > 1]
    if dups:
        raise ValueError(f"duplicate task keys: {', '.join(map(repr, dups[:5]))}")
    if workers < 1:
        raise InputError("workers", "must be >= 1")
    out = Path(out_dir)
    path = out / filename
    with folder_lock(out):
        wanted = set(keys)
        done = {k: v for k, v in read_records(path).items() if k in wanted}
        todo = [t for t in tasks if t.key not in done]
        if todo:
            writer = _Log(path)
            try:
                with _progress_bar(progress, len(tasks), len(done), label) as bar, \
                        _executor(workers, scheduler, executor) as (ex, window):
                    for i, rec in _stream(todo, fn, ex, window):
                        rec = {**rec, "key": todo[i].key}
                        done[todo[i].key] = writer.append(rec)
                        bar.advance(bar.task_ids[0])
                        bar.refresh()
            finally:
                writer.close()
    return [done[k] for k in keys]


@contextlib.contextmanager
def run_local_cluster(
    n_workers: int = 2, processes: bool = True, threads_per_worker: int = 1
) -> Iterator[str]:
    """A Dask ``LocalCluster`` on this machine for the duration of a ``with``; yields its address.

    ``processes=False`` runs the workers as threads of this process (fast to start; the address is
    then ``inproc://``, usable from this process only). Listens on 127.0.0.1 only, no dashboard.
    """
    from distributed import LocalCluster

    kwargs: dict[str, Any] = {"host": "127.0.0.1"} if processes else {}
    with LocalCluster(n_workers=n_workers, processes=processes,
                      threads_per_worker=threads_per_worker, dashboard_address=None,
                      silence_logs=logging.ERROR, **kwargs) as cluster:
        yield str(cluster.scheduler_address)
