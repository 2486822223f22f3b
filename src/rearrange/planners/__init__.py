"""The planners, one per module, each ``plan(scene, stop, rng, params) -> Result``.

:data:`PLANNERS` is the explicit registry the CLI lists. A planner module defines ``plan`` and a
``Params`` dataclass whose defaults are its documented defaults.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rearrange.result import Result
from rearrange.scene import Scene
from rearrange.stop import Stop

PlannerFn = Callable[[Scene, Stop, np.random.Generator, Any], Result]


@dataclass(frozen=True)
class PlannerSpec:
    """A registered planner: its module (imported on first use) and a one-line description."""

    name: str
    module: str
    description: str

    def load(self) -> Any:
        """The planner module (``plan`` and ``Params``)."""
        return importlib.import_module(self.module)

    @property
    def run(self) -> PlannerFn:
        """The planner function (a scene with optional variants goes through
        :mod:`rearrange.planners.labelled`)."""
        module = self.load()
        fn: PlannerFn = module.plan

        def run(scene: Scene, stop: Stop, rng: np.random.Generator, params: Any) -> Result:
            if scene.variants:
                from rearrange.planners import labelled

                return labelled.run(self.name, module, scene, stop, rng, params)
            return fn(scene, stop, rng, params)

        return run

    @property
    def params(self) -> type:
        """The planner's parameter dataclass."""
        cls: type = self.load().Params
        return cls


PLANNERS: dict[str, PlannerSpec] = {
    spec.name: spec
    for spec in (
        PlannerSpec("greedy", "rearrange.planners.greedy",
                    "the paper's greedy search (section 3): nearest free goal first, else clear "
                    "the spot most goals need"),
        PlannerSpec("clear-then-place", "rearrange.planners.clear_then_place",
                    "the paper's trivial solution (section 2.2): clear every blocking object to a "
                    "buffer, then place all in a travel-optimised order"),
        PlannerSpec("constructive", "rearrange.planners.constructive",
                    "the paper's constructive heuristic (section 2.3): 30 plans grown by "
                    "goal-centred mutations accepted when Phi12 does not increase"),
        PlannerSpec("ga", "rearrange.planners.ga",
                    "the paper's genetic algorithm (section 2.4) on the constructive population: "
                    "reinsert/swap/invert/reposition mutations, suffix crossover"),
        PlannerSpec("dependency", "rearrange.planners.dependency",
                    "fewest actions, then shortest path: FVS-planned lazy buffers, order "
                    "optimised under the dependency constraints, anytime improvement"),
        PlannerSpec("exact", "rearrange.planners.exact",
                    "optimal for small scenes (n <= 8): fewest actions, then shortest path, "
                    "over a stated candidate set of buffer poses"),
    )
}

#: The planner ``rearrange plan`` uses without ``--planner``: the strongest one.
DEFAULT_PLANNER = "dependency"


def get(name: str) -> PlannerSpec:
    """The planner called ``name``; ``KeyError`` naming the known ones otherwise."""
    try:
        return PLANNERS[name]
    except KeyError:
        raise KeyError(f"unknown planner {name!r} (known: {', '.join(PLANNERS)})") from None
