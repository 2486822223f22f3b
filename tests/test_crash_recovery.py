"""Crashes and concurrency, with real processes: SIGKILL at seeded random moments during
``rearrange bench`` and ``rearrange experiment`` (20 trials), then a rerun whose records equal an
uninterrupted run's; a Dask worker killed mid-sweep; two sweeps into one folder; a kill during an
atomic write."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cli_harness import EXE

pytestmark = pytest.mark.slow

#: Fields that depend on the clock, not on the seed.
TIMING = {"time_s", "over_time", "stats", "info", "iterations_done", "bound_time_s",
          "planning_time_s"}

BENCH = ["bench", "--suite", "smoke", "--planners", "greedy,clear-then-place", "-t", "2"]
EXPERIMENT = ["experiment", "best", "--runs", "2", "--iterations", "1"]


def _env() -> dict[str, str]:
    return {**os.environ, "MPLBACKEND": "Agg"}


def _lines(path: Path) -> list[bytes]:
    return path.read_bytes().splitlines(keepends=True) if path.exists() else []


def _records(folder: Path) -> dict[str, dict[str, Any]]:
    """Every complete record of every ``*.jsonl`` file, checking that no key appears twice."""
    out: dict[str, dict[str, Any]] = {}
    for f in sorted(folder.glob("*.jsonl")):
        for line in _lines(f):
            if not line.endswith(b"\n"):
                continue  # a line cut short by the kill: the rerun must trim it
            rec = json.loads(line)
            key = f"{f.name}:{rec['key']}"
            assert key not in out, f"{key} recorded twice"
            out[key] = _untimed(rec)
    return out


def _untimed(x: Any) -> Any:
    """``x`` without the clock's fields (at any depth: a kept plan has its planning time)."""
    if isinstance(x, dict):
        return {k: _untimed(v) for k, v in x.items() if k not in TIMING}
    if isinstance(x, list):
        return [_untimed(v) for v in x]
    return x


def _kill_trials(args: list[str], tmp: Path, trials: int, seed: int) -> None:
    ref = tmp / "reference"
    t0 = time.perf_counter()
    done = subprocess.run([EXE, *args, "-o", str(ref)], capture_output=True, text=True,
                          env=_env(), timeout=600)
    duration = time.perf_counter() - t0
    assert done.returncode == 0, done.stderr
    expected = _records(ref)
    assert expected
    rng = np.random.default_rng(seed)
    out = tmp / "killed"
    killed = 0
    for _ in range(trials):
        p = subprocess.Popen([EXE, *args, "-o", str(out)], stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, env=_env())
        time.sleep(float(rng.uniform(0.15, 0.9)) * duration)
        if p.poll() is None:
            p.send_signal(signal.SIGKILL)
            killed += 1
        p.wait(timeout=60)
        assert p.stderr is not None
        err = p.stderr.read().decode()
        p.stderr.close()
        assert "Traceback" not in err, err
        got = _records(out)  # parses every complete line; no key twice
        assert set(got) <= set(expected)
    assert killed >= trials // 2  # most trials really were cut short
    rerun = subprocess.run([EXE, *args, "-o", str(out)], capture_output=True, text=True,
                           env=_env(), timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    for f in out.glob("*.jsonl"):
        assert all(line.endswith(b"\n") for line in _lines(f))  # no partial line left
    assert _records(out) == expected


def test_bench_killed_at_random_moments(tmp_path: Path) -> None:
    _kill_trials(BENCH, tmp_path, trials=12, seed=1)


def test_experiment_killed_at_random_moments(tmp_path: Path) -> None:
    _kill_trials(EXPERIMENT, tmp_path, trials=8, seed=2)


def test_second_sweep_into_the_same_folder_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "out"
    slow = ["bench", "--suite", "smoke", "--planners", "ga", "-t", "1"]
    first = subprocess.Popen([EXE, *slow, "-o", str(out)], stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, env=_env())
    lock = out / ".rearrange.lock"
    deadline = time.monotonic() + 60
    while not (lock.exists() and lock.read_text().startswith(str(first.pid))):
        assert time.monotonic() < deadline and first.poll() is None
        time.sleep(0.05)
    second = subprocess.run([EXE, *slow, "-o", str(out)], capture_output=True, text=True,
                            env=_env(), timeout=120)
    assert second.returncode == 2
    assert second.stderr.strip() == (
        f"rearrange: --output: {out} is in use by another run (PID {first.pid}, lock {lock}): "
        "wait for it to finish, or use another folder")
    assert first.wait(timeout=300) == 0
    recs = _records(out)  # every line parses, no key twice
    assert len([k for k in recs if k.startswith("results.jsonl:")]) == 4


def test_stale_lock_of_a_dead_process_is_taken_over(tmp_path: Path) -> None:
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "out"
    out.mkdir()
    (out / ".rearrange.lock").write_text(f"{dead.pid} somehost\n")
    done = subprocess.run([EXE, *BENCH, "-o", str(out)], capture_output=True, text=True,
                          env=_env(), timeout=300)
    assert done.returncode == 0, done.stderr
    assert len(_records(out)) == 4 + 8  # scenes and runs


def test_refused_run_leaves_no_new_folder(tmp_path: Path) -> None:
    out = tmp_path / "never"
    done = subprocess.run([EXE, "bench", "--suite", "nope", "--planners", "greedy", "-o",
                           str(out)], capture_output=True, text=True, env=_env(), timeout=120)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_dask_worker_killed_mid_sweep(tmp_path: Path) -> None:
    """SIGKILL one of two workers once the first record is in: the scheduler reruns its tasks
    elsewhere (the nanny restarts it) and every run is recorded exactly once."""
    distributed = pytest.importorskip("distributed")
    from rearrange.experiments.runner import Task, read_records, run_local_cluster, run_tasks
    from rearrange.experiments.suites import suite

    scenes = [i.scene().to_dict() for i in suite("smoke", 1, 0)]
    tasks = [Task(key=f"ga-{k}", scene=scenes[k % len(scenes)], planner="ga", seed=k,
                  time_limit=0.5, bound_time=None) for k in range(12)]
    killed: list[int] = []
    with run_local_cluster(n_workers=2) as address:
        client = distributed.Client(address)
        pids = list(client.run(os.getpid).values())
        results = tmp_path / "results.jsonl"

        def kill_one() -> None:
            deadline = time.monotonic() + 120
            while not _lines(results) and time.monotonic() < deadline:
                time.sleep(0.02)
            os.kill(pids[0], signal.SIGKILL)
            killed.append(len(_lines(results)))

        killer = threading.Thread(target=kill_one)
        killer.start()
        recs = run_tasks(tasks, tmp_path, scheduler=address, progress=False)
        killer.join()
        client.close()
    assert killed and killed[0] < len(tasks)  # the kill came mid-sweep
    assert [r["key"] for r in recs] == [t.key for t in tasks]
    lines = _lines(tmp_path / "results.jsonl")
    assert len(lines) == len(tasks)
    assert set(read_records(tmp_path / "results.jsonl")) == {t.key for t in tasks}
    assert all(r["status"] != "error" for r in recs), [r["error"] for r in recs]


WRITER = """
import sys
from rearrange.io import write_bytes
target, a, b = sys.argv[1], b"A" * 2_000_000, b"B" * 2_000_000
print("ready", flush=True)
k = 0
while True:
    write_bytes(target, a if k % 2 else b)
    k += 1
"""


def test_kill_during_atomic_write_leaves_old_or_new(tmp_path: Path) -> None:
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")
    rng = np.random.default_rng(3)
    allowed = {b"old", b"A" * 2_000_000, b"B" * 2_000_000}
    for _ in range(12):
        p = subprocess.Popen([sys.executable, "-c", WRITER, str(target)], stdout=subprocess.PIPE)
        assert p.stdout is not None
        assert p.stdout.readline().strip() == b"ready"
        time.sleep(float(rng.uniform(0.0, 0.3)))
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=30)
        p.stdout.close()
        assert target.read_bytes() in allowed
    assert target.read_bytes() != b"old"  # the writer did replace it
