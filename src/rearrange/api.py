"""The one-call API: :func:`plan` runs a registered planner with a seed and a time limit."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from rearrange import planners
from rearrange.examples import example_path, example_scene
from rearrange.params import from_dict
from rearrange.plans import Plan
from rearrange.result import Result, Status
from rearrange.scene import Scene
from rearrange.stop import OnImprovement, Stop, make_stop


def make_params(planner: str, params: Any = None) -> Any:
    """The planner's ``Params`` from None, a dict (unknown keys are an error) or an instance."""
    cls = planners.get(planner).params
    if params is None:
        return cls()
    if isinstance(params, cls):
        return params
    if isinstance(params, dict):
        return from_dict(cls, params, "parameters", planner)
    raise TypeError(f"params must be None, a dict or {cls.__name__}")


def plan(
    scene: Scene,
    planner: str | None = None,
    seed: int = 0,
    time_limit: float | None = 10.0,
    iterations: int | None = None,
    params: Any = None,
    stop: Stop | None = None,
    on_plan: Callable[[Plan], None] | None = None,
) -> Result:
    """Plan ``scene`` with ``planner`` (default: the strongest), seeded and time-limited.

    The same seed gives the same plan. The returned plan records planner, seed, parameters and
    planning time, and has been checked by the simulator. ``on_plan`` is called with every
    better plan as it is found (each checked by the simulator, ``planning_time_s`` the seconds
    since the start): the anytime stream; planners that find one plan report it once, at the end.
    """
    name = planner or planners.DEFAULT_PLANNER
    spec = planners.get(name)
    par = make_params(name, params)
    rng = np.random.default_rng(seed)
    crit = stop if stop is not None else make_stop(time_limit, iterations)
    heard: list[Plan] = []

    def stamp(p: Plan, seconds: float) -> Plan:
        return p.model_copy(update={"planner": name, "seed": seed, "planning_time_s": seconds,
                                    "parameters": dataclasses.asdict(par)})

    def hear(p: Any, seconds: float) -> None:
        heard.append(p)
        if on_plan is not None:
            on_plan(stamp(p, seconds))

    if on_plan is not None:
        crit = OnImprovement(crit, hear)
    t0 = time.perf_counter()
    result = spec.run(scene, crit, rng, par)
    result.runtime = time.perf_counter() - t0
    if result.plan is not None:
        result.plan = stamp(result.plan, result.runtime)
        if on_plan is not None and (not heard or heard[-1].actions != result.plan.actions):
            on_plan(result.plan)
    elif result.status.solved:
        result.message = f"internal error: {name} reported {result.status.value} without a plan"
        result.status = Status.ERROR
    return result


__all__ = ["example_path", "example_scene", "make_params", "plan"]
