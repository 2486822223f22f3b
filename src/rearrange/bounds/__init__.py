"""Proven lower bounds on any valid plan of a scene (contract, "Metrics"; docs/benchmarks.md).

- :mod:`~rearrange.bounds.graph`: the dependency graph;
- :mod:`~rearrange.bounds.fvs`: minimum feedback vertex sets;
- ``action_bound = n_misplaced + |MFVS|`` and the loaded-path bound ``direct_path`` (here);
- :mod:`~rearrange.bounds.path`: the tool-path bound of plans with a given number of actions
  (with :mod:`~rearrange.bounds.sequence_lp`, its event sequence as a linear program).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from rearrange.bounds.fvs import FVS, greedy_fvs, is_acyclic_without, minimum_fvs
from rearrange.bounds.graph import dependency_graph
from rearrange.metrics import direct_path

if TYPE_CHECKING:
    from rearrange.scene import Scene

__all__ = ["FVS", "Bounds", "action_bound", "dependency_graph", "direct_path", "greedy_fvs",
           "is_acyclic_without", "lower_bounds", "minimum_fvs"]


@dataclass(frozen=True)
class Bounds:
    """Lower bounds of one scene: actions and loaded path."""

    n_misplaced: int
    fvs: FVS
    direct_path: float

    @property
    def action_bound(self) -> int:
        """``n_misplaced + |MFVS|`` (the proven lower bound of the FVS when not optimal)."""
        return self.n_misplaced + self.fvs.lower_bound


def lower_bounds(scene: Scene, time_limit: float = 5.0) -> Bounds:
    """The contract's lower bounds of ``scene``; with interchangeable objects or objects
    without a goal, valid for every assignment a plan can choose (``bounds.assignment``)."""
    if {"class", "no-goal"} & scene.variants:
        from rearrange.bounds.assignment import fewest_moved, sure_graph

        fvs = minimum_fvs(sure_graph(scene), time_limit)
        return Bounds(fewest_moved(scene), fvs, direct_path(scene))
    fvs = minimum_fvs(dependency_graph(scene), time_limit)
    return Bounds(int(scene.misplaced.sum()), fvs, direct_path(scene))


def action_bound(scene: Scene, time_limit: float = 5.0) -> int:
    """``n_misplaced + |minimum feedback vertex set|`` of the dependency graph."""
    return lower_bounds(scene, time_limit).action_bound
