"""Any registered planner on a variant scene (docs/variants.md), through labelled scenes.

Interchangeable objects and objects without a goal are resolved by :mod:`rearrange.variants`
into labelled scenes (candidate assignments); the planner plans each within a share of the
time, every plan is checked by the extended validator on the variant scene, and the best one
(fewest actions, then shortest path) is returned. Buffer zones and keep-out regions stay in the
labelled scene: a planner handles them only when :data:`REGION_SUPPORT` lists them;
otherwise the answer is ``unsupported``, naming the variant. A planner's proof of infeasibility
covers one labelled scene only (or does not know the regions), so it becomes ``no plan found``.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any

import numpy as np

from rearrange import variants
from rearrange.metrics import plan_metrics
from rearrange.planners.common import failed
from rearrange.result import Result, Status
from rearrange.scene import Scene
from rearrange.stop import AnyOf, MaxRuntime, Stop, notify, remaining
from rearrange.validation import validate

#: The most assignments an exhaustive planner tries one by one.
MAX_ASSIGNMENTS = 24
#: The region variants each planner handles in its buffer candidates and placement tests;
#: a planner not listed handles none (its paper has no such regions: ``unsupported``).
REGION_SUPPORT: dict[str, frozenset[str]] = {
    "dependency": variants.REGION_VARIANTS,
    "greedy": variants.REGION_VARIANTS,
    "clear-then-place": variants.REGION_VARIANTS,
    "exact": variants.REGION_VARIANTS,
}
#: Facts in a planner's ``info`` that hold for its labelled scene only (renamed ``labelled_*``).
LABELLED_FACTS = frozenset({"action_bound", "lower_bound_actions", "lower_bound_path", "fvs"})
#: Planners that try every assignment (up to :data:`MAX_ASSIGNMENTS`), so that their
#: optimality holds over all of them.
EXHAUSTIVE = frozenset({"exact"})


def _share(stop: Stop, parts: int) -> Stop:
    left = remaining(stop)
    if not math.isfinite(left) or parts <= 1:
        return stop
    return AnyOf([stop, MaxRuntime(max(left / parts, 1e-3))])


class _Lifted:
    """A labelled run's criterion: asks ``inner``; a better plan the planner reports
    (:func:`rearrange.stop.notify`) is lifted to the variant ``scene``, checked by the extended
    validator and passed on when it beats every plan passed on so far (``seen``)."""

    def __init__(self, inner: Stop, scene: Scene, seen: list[tuple[int, float]]):
        self.inner, self.scene, self.seen = inner, scene, seen

    def __call__(self, best_cost: float) -> bool:
        return self.inner(best_cost)

    def remaining(self) -> float:
        """The inner criterion's seconds left."""
        return remaining(self.inner)

    def improved(self, plan: Any) -> None:
        """Lift, check and pass on a better labelled plan."""
        lifted = variants.lift(plan, self.scene)
        if not validate(lifted).valid:
            return
        m = plan_metrics(lifted)
        key = (m.actions, m.path_length)
        if self.seen and key >= self.seen[0]:
            return
        self.seen[:] = [key]
        notify(self.inner, lifted)


def _no_false_proof(res: Result, scene: Scene) -> Result:
    if res.status is Status.INFEASIBLE and scene.variants:
        res.status = Status.NO_PLAN
        res.message = (f"{res.message} (the planner's proof does not cover the variants "
                       f"{', '.join(sorted(scene.variants))}: nothing is claimed)")
    return res


def run(name: str, module: ModuleType, scene: Scene, stop: Stop, rng: np.random.Generator,
        params: Any) -> Result:
    """``module.plan`` on the variant ``scene``, by the rules of the module docstring."""
    supported = REGION_SUPPORT.get(name, frozenset())
    missing = sorted((scene.variants & variants.REGION_VARIANTS) - supported)
    if missing:
        return failed(f"{name} does not support the variant(s) {', '.join(missing)} "
                      "(docs/variants.md)", Status.UNSUPPORTED)
    if not scene.variants & variants.RESOLVED:
        return _no_false_proof(module.plan(scene, stop, rng, params), scene)
    free = any(goal is None for goal in _first_choice(scene))
    exhaustive = name in EXHAUSTIVE
    every = variants.assignments(scene, MAX_ASSIGNMENTS) if exhaustive else None
    try:
        if every is not None:
            labs = [variants.label(scene, g, rng, "every assignment, one by one")
                    for g in every]
        else:
            labs = list(variants.labelled_scenes(scene, rng))
    except variants.Unresolvable as exc:
        return failed(f"{name}: {exc}")
    best: tuple[tuple[int, float], Result] | None = None
    answers: list[Result] = []
    iterations = 0
    seen: list[tuple[int, float]] = []
    for t, lab in enumerate(labs):
        res = module.plan(lab.scene, _Lifted(_share(stop, len(labs) - t), scene, seen), rng,
                          params)
        iterations += res.iterations
        answers.append(res)
        if res.plan is None or not res.status.solved:
            continue
        plan = variants.lift(res.plan, scene)
        v = validate(plan)
        if not v.valid:
            res.status, res.message = Status.NO_PLAN, f"labelled plan invalid here: {v.reason}"
            continue
        m = plan_metrics(plan)
        res.plan = plan
        res.info.update(variants.summary(lab))
        key = (m.actions, m.path_length)
        if best is None or key < best[0]:
            best = (key, res)
    if best is None:
        return _none(name, answers, len(labs))
    res = best[1]
    # The planner's bounds hold for its labelled scene (one assignment) only.
    for fact in [f for f in res.info if f in LABELLED_FACTS]:
        res.info[f"labelled_{fact}"] = res.info.pop(fact)
    from rearrange.bounds import lower_bounds

    res.info["action_bound"] = lower_bounds(scene, time_limit=1.0).action_bound
    res.iterations = iterations
    res.cost = best[0][1]
    proven = res.status is Status.OPTIMAL and every is not None and not free
    if best[0][0] == 0:
        res.status, res.message = Status.OPTIMAL, "no action is needed"
    elif res.status is Status.OPTIMAL and not proven:
        res.status = Status.FEASIBLE
        res.message = ("optimal for the chosen assignment only "
                       f"({len(labs)} of the possible assignments tried"
                       + ("; objects without a goal end at a chosen pose" if free else "")
                       + ")")
    elif proven:
        res.message = (f"optimal over all {len(labs)} assignments of the classes; "
                       f"{res.message}").rstrip("; ")
    return res


def _first_choice(scene: Scene) -> list[int | None]:
    """Which objects get a goal under any assignment (None: the object may end anywhere)."""
    out: list[int | None] = [None] * scene.n
    for members, owners in scene.groups:
        if len(owners) == len(members):
            for i in members:
                out[i] = i
    return out


def _none(name: str, answers: list[Result], tried: int) -> Result:
    statuses = {r.status for r in answers}
    if statuses == {Status.UNSUPPORTED}:
        return failed(answers[0].message, Status.UNSUPPORTED)
    if Status.ERROR in statuses:
        err = next(r for r in answers if r.status is Status.ERROR)
        return failed(err.message, Status.ERROR)
    why = answers[0].message if answers else "no labelled scene"
    return failed(f"{name}: no plan for the {tried} labelled scene(s) tried ({why}); "
                  "nothing is claimed for the other assignments")
