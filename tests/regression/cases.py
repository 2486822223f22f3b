"""The fixed scenes and iteration-bound planner runs whose plans the regression test records.

Two groups, in two data files: ``polygonal`` (rectangles and polygons only) and ``round`` (any
circle or ellipse), because the placement rule for curved footprints is expected to change on its
own and then only ``round`` is re-recorded. Every run is bounded by iterations, never by the clock,
so the same code gives the same plan on any machine.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from rearrange import Scene, plan, planners, validate
from rearrange.experiments.suites import suite
from rearrange.generate import generate

DATA = Path(__file__).parent / "data"
GROUPS = ("polygonal", "round")

#: Iterations per planner (greedy and clear-then-place run once), and parameters that keep the
#: slow ones to a second or so per scene.
ITERATIONS: dict[str, int] = {
    "greedy": 1, "clear-then-place": 1, "constructive": 150, "ga": 15, "dependency": 15,
    "exact": 5,
}
#: ``max_time`` / ``seed_time``: clocks that would otherwise end a run on a loaded machine.
PARAMS: dict[str, dict[str, Any]] = {
    "dependency": {"max_time": 1e4},
    "exact": {"grid": 6, "samples": 16, "seed_iterations": 20, "seed_time": 1e4},
}
SEED = 0

#: Generated scenes: (shape, objects, density, seed) in a 100 x 100 workspace.
GENERATED = [(shape, 5, 0.25, 0) for shape in ("rectangle", "polygon", "circle", "ellipse",
                                               "mixed")]


def generated_scene(shape: str, n: int, density: float, seed: int) -> Scene:
    """One generated scene of the fixed set."""
    return generate(n, density, shape, seed, width=100.0, height=100.0)


def group_of(scene: Scene) -> str:
    """``round`` when any footprint is a circle or an ellipse, else ``polygonal``."""
    kinds = {o.shape.type for o in scene.objects} | {o.shape.type for o in scene.obstacles}
    return "round" if kinds & {"circle", "ellipse"} else "polygonal"


def build_scenes() -> dict[str, Scene]:
    """Every scene of the fixed set by name (smoke suite incl. the bundled example, one scene
    of the paper suite, generated scenes of every shape)."""
    out: dict[str, Scene] = {}
    for inst in suite("smoke"):
        out[inst.name] = inst.scene()
    for inst in suite("paper", runs=1)[1:2]:  # [0] is the bundled example again
        out[inst.name] = inst.scene()
    for shape, n, d, s in GENERATED:
        out[f"gen-{shape}-n{n}-d{d}-s{s}"] = generated_scene(shape, n, d, s)
    return out


def _r(v: float) -> float:
    return round(float(v), 6) + 0.0  # + 0.0: no "-0.0" in the files


def run(scene: Scene, planner: str) -> dict[str, Any]:
    """The recorded outcome of one planner run: status, iterations, actions (rounded to 1e-6)."""
    res = plan(scene, planner=planner, seed=SEED, time_limit=None,
               iterations=ITERATIONS[planner], params=PARAMS.get(planner))
    out: dict[str, Any] = {"status": str(res.status), "iterations": res.iterations}
    if res.plan is not None:
        v = validate(res.plan)
        assert v.valid, f"{planner} on {scene.name}: invalid plan ({v.reason})"
        out["actions"] = [
            [a.object, [_r(a.pick.x), _r(a.pick.y), _r(a.pick.theta)],
             [_r(a.place.x), _r(a.place.y), _r(a.place.theta)], to]
            for a, to in zip(res.plan.actions, res.plan.targets(), strict=True)
        ]
        out["path_length"] = _r(res.cost)
    return out


def data_path(group: str) -> Path:
    """The data file of ``group``."""
    return DATA / f"{group}.json"


def load(group: str) -> dict[str, Any]:
    """The recorded data of ``group``: ``{"scenes": {name: scene dict}, "runs": {name:
    {planner: outcome}}}``."""
    data: dict[str, Any] = json.loads(data_path(group).read_text())
    return data


def planner_names() -> list[str]:
    """Every registered planner."""
    return list(planners.PLANNERS)
