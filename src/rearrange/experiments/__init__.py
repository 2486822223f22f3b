"""Experiments, sweeps and benchmarks: the Executor-based runner, benchmark suites, ``bench``."""

from __future__ import annotations

from rearrange.experiments.runner import (
    RESULTS,
    Task,
    check_scheduler,
    jsonable,
    read_records,
    run_local_cluster,
    run_task,
    run_tasks,
)

__all__ = [
    "RESULTS",
    "Task",
    "check_scheduler",
    "jsonable",
    "read_records",
    "run_local_cluster",
    "run_task",
    "run_tasks",
]
