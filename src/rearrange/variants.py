"""Variant scenes resolved into labelled ones (docs/variants.md).

A scene with interchangeable objects (a class) or objects without a goal leaves a choice to the
plan: which object ends on which goal pose, and where an object without a goal ends. A
*labelled* scene fixes that choice: every object gets one goal of its own and no class, so any
planner can plan it; buffer zones, keep-out regions and ``buffers_in_workspace`` stay as they
are. A plan of a labelled scene is a plan of the variant scene (its end state fills every goal
pose with an object of the right class), checked again by the extended validator.

- :func:`labelled_scenes`: candidate labelled scenes, best guess first (fewest objects moved,
  then fewest dependency edges or the shortest direct path; objects already on a goal pose of
  their class keep it).
- :func:`assignments`: every assignment, for the exact planner on small scenes.
- :func:`drop_returns`: the post-pass that removes the final "back to the start" move of an
  object without a goal when the plan stays valid without it.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rearrange.placement import conflict_pairs, same_pose
from rearrange.plans import Action, Plan
from rearrange.scene import Scene
from rearrange.validation import validate

#: Variants a labelled scene resolves (the others stay in the labelled scene).
RESOLVED = frozenset({"class", "no-goal"})
#: Variants that restrict where buffers go; a planner declares support for them (``VARIANTS``).
REGION_VARIANTS = frozenset({"buffer-zones", "keep-out"})


class Unresolvable(ValueError):
    """No labelled scene could be built (e.g. an object without a goal blocks a goal and no
    place for it was found); the message says why."""


@dataclass(frozen=True)
class Labelled:
    """A labelled scene and the choice it fixes: ``goal_of[k]`` the object whose goal object
    ``k`` takes (None: ``k`` may end anywhere; its labelled goal is a free pose)."""

    scene: Scene
    goal_of: tuple[int | None, ...]
    note: str


def _moved_cost(scene: Scene, members: Sequence[int], owners: Sequence[int]
                ) -> NDArray[np.float64]:
    """``1`` where member ``r`` would have to move to fill owner ``c``'s goal."""
    return np.array([[0.0 if same_pose(scene.starts[i], scene.goals[j]) else 1.0
                      for j in owners] for i in members]).reshape(len(members), len(owners))


def _dist(scene: Scene, members: Sequence[int], owners: Sequence[int]) -> NDArray[np.float64]:
    s = scene.starts[list(members), :2]
    g = scene.goals[list(owners), :2]
    return np.hypot(s[:, None, 0] - g[None, :, 0], s[:, None, 1] - g[None, :, 1])


def _self_conflict(scene: Scene, members: Sequence[int], owners: Sequence[int]
                   ) -> NDArray[np.float64]:
    """``1`` where member ``r``'s start conflicts with owner ``c``'s goal: taking that goal
    turns a dependency edge from ``r`` into none."""
    out = np.zeros((len(members), len(owners)))
    a, b = conflict_pairs(scene.start_prints.take(list(members)),
                          scene.goal_prints.take(list(owners)), scene.clearance)
    out[a, b] = 1.0
    return out


def _assign(cost: NDArray[np.float64]) -> dict[int, int]:
    """Optimal rows -> columns for a (members x goals) cost, members >= goals."""
    from scipy.optimize import linear_sum_assignment

    rows, cols = linear_sum_assignment(cost.T)
    return {int(c): int(r) for r, c in zip(rows, cols, strict=True)}


def _matchings(scene: Scene, rng: np.random.Generator, extra: int
               ) -> list[tuple[str, tuple[int | None, ...]]]:
    """Candidate choices ``goal_of`` (object -> goal owner), deduplicated, best guess first."""
    diag = math.hypot(scene.workspace.width, scene.workspace.height)
    scale = diag * max(1, scene.n)
    named: list[tuple[str, tuple[int | None, ...]]] = []
    recipes: list[tuple[str, float, float]] = [("fewest moves, then shortest direct path", 0, 0),
                                               ("fewest moves, then fewest dependencies", 1, 0)]
    recipes += [(f"fewest moves, then a random tie-break #{t + 1}", 0, 1) for t in range(extra)]
    for name, dep_w, noise in recipes:
        goal_of: list[int | None] = [None] * scene.n
        for members, owners in scene.groups:
            if not owners:
                continue
            cost = 1e6 * scale * _moved_cost(scene, members, owners) + _dist(scene, members,
                                                                             owners)
            if dep_w:
                cost -= 1e3 * scale * _self_conflict(scene, members, owners)
            if noise:
                cost += rng.uniform(0, diag, size=cost.shape)
            for r, c in _assign(cost).items():
                goal_of[members[r]] = owners[c]
        key = tuple(goal_of)
        if all(key != k for _, k in named):
            named.append((name, key))
    return named


def assignments(scene: Scene, cap: int) -> list[tuple[int | None, ...]] | None:
    """Every choice of goals for the classes (objects without a goal end anywhere), or None when
    there are more than ``cap``."""
    per_group: list[list[tuple[tuple[int, int], ...]]] = []
    count = 1
    for members, owners in scene.groups:
        if not owners:
            continue
        options = [tuple(zip(pick, owners, strict=True))
                   for pick in itertools.permutations(members, len(owners))]
        count *= len(options)
        if count > cap:
            return None
        per_group.append(options)
    out = []
    for combo in itertools.product(*per_group):
        goal_of: list[int | None] = [None] * scene.n
        for part in combo:
            for i, j in part:
                goal_of[i] = j
        out.append(tuple(goal_of))
    return out


def _free_pose(scene: Scene, k: int, taken: list[int], stay: list[int],
               dests: dict[int, NDArray[np.float64]], rng: np.random.Generator
               ) -> NDArray[np.float64] | None:
    """A pose for object ``k`` (it may end anywhere, but its start blocks a goal) inside the
    workspace where a buffer may go, clear of obstacles, of every goal footprint in ``taken``,
    of the starts of the free objects that ``stay`` and of the poses in ``dests``; few start
    conflicts, near its start."""
    if not scene.buffers_in_workspace:
        return None
    body = scene.bodies[k]
    lay = scene.layout()
    for j in range(scene.n):
        lay.lift(j)
    ws = scene.workspace
    diag = math.hypot(ws.width, ws.height)
    start = scene.starts[k]
    fixed = [scene.goal_prints.take(taken)] if taken else []
    if stay:
        fixed.append(scene.start_prints.take(stay))
    fixed += [scene.bodies[j].prints(p.reshape(1, 3)) for j, p in dests.items()]
    from rearrange.placement import Footprints

    blockers = Footprints.concat(fixed) if fixed else None
    for scale in (0.05, 0.15, 0.4, None):
        if scale is None:
            xy = scene.rules.sample_xy(rng, 512, body.radius)
        else:
            xy = rng.normal(start[:2], scale * diag, size=(256, 2))
        cand = np.column_stack([xy, np.full(len(xy), start[2])])
        # Goal sets of the labelled scene are unknown here: test as a buffer placement.
        lay.goal_sets = None
        ok = lay.free_mask(k, cand, blockers) & scene.rules.inside(body.bounds(cand))
        cand = cand[ok]
        if len(cand):
            starts = scene.start_prints.take([j for j in range(scene.n) if j != k])
            qi, _ = conflict_pairs(body.prints(cand), starts, scene.clearance)
            hits = np.bincount(qi, minlength=len(cand))
            d = np.hypot(cand[:, 0] - start[0], cand[:, 1] - start[1])
            best = int(np.lexsort((d, hits))[0])
            return np.asarray(cand[best], dtype=float)
    return None


def label(scene: Scene, goal_of: Sequence[int | None], rng: np.random.Generator,
          note: str = "") -> Labelled:
    """The labelled scene of one choice ``goal_of``; :class:`Unresolvable` when an object
    that may end anywhere blocks a goal and no free pose was found for it."""
    taken = [j for j in goal_of if j is not None]
    goal_cover = scene.goal_prints.take(taken)
    blocks = np.zeros(scene.n, dtype=bool)
    if taken:
        a, _ = conflict_pairs(scene.start_prints, goal_cover, scene.clearance)
        blocks[a] = True
    dests: dict[int, NDArray[np.float64]] = {}
    stay = [k for k in range(scene.n) if goal_of[k] is None and not blocks[k]]
    for k in range(scene.n):
        if goal_of[k] is None and blocks[k]:
            p = _free_pose(scene, k, taken, stay, dests, rng)
            if p is None:
                where = ("in the workspace" if scene.buffers_in_workspace else
                         "(buffers_in_workspace is false: a pose in a zone cannot be a goal)")
                raise Unresolvable(f"object {scene.objects[k].id!r} may end anywhere but its "
                                   f"start blocks a goal, and no free pose {where} was found "
                                   "for it")
            dests[k] = p
    d = scene.to_dict()
    objs = []
    for k, od in enumerate(d["objects"]):
        od = {x: v for x, v in od.items() if x != "class"}
        j = goal_of[k]
        if j is not None:
            od["goal"] = scene.objects[j].target.model_dump()
        elif k in dests:
            p = dests[k]
            od["goal"] = {"x": float(p[0]), "y": float(p[1]), "theta": float(p[2])}
        else:
            od["goal"] = scene.objects[k].start.model_dump()
        objs.append(od)
    d["objects"] = objs
    return Labelled(Scene.from_dict(d), tuple(goal_of), note)


def labelled_scenes(scene: Scene, rng: np.random.Generator, extra: int = 1
                    ) -> Iterator[Labelled]:
    """Candidate labelled scenes of ``scene``, best guess first (choices that cannot be
    resolved are skipped; if none can, the first one's :class:`Unresolvable` is raised)."""
    first: Unresolvable | None = None
    any_ok = False
    for note, goal_of in _matchings(scene, rng, extra):
        try:
            lab = label(scene, goal_of, rng, note)
        except Unresolvable as exc:
            first = first or exc
            continue
        any_ok = True
        yield lab
    if not any_ok and first is not None:
        raise first


def lift(labelled_plan: Plan, scene: Scene) -> Plan:
    """The labelled plan as a plan of the variant ``scene`` (same actions), post-processed by
    :func:`drop_returns`."""
    plan = labelled_plan.model_copy(update={"scene": scene})
    return drop_returns(plan)


def drop_returns(plan: Plan) -> Plan:
    """Drop the last action of an object without a goal (or a class member that fills none)
    when it only puts the object back where it started and the plan stays valid without it."""
    sc = plan.scene
    acts: list[Action] = list(plan.actions)
    for k, o in enumerate(sc.objects):
        if len(sc.goal_sets[k]) and o.goal is not None:
            continue
        last = max((t for t, a in enumerate(acts) if a.object == o.id), default=None)
        if last is None or not acts[last].place.same(o.start):
            continue
        trial = [*acts[:last], *acts[last + 1:]]
        candidate = plan.model_copy(update={"actions": tuple(trial)})
        if validate(candidate).valid:
            acts = trial
    return plan.model_copy(update={"actions": tuple(acts)})


def summary(lab: Labelled) -> dict[str, Any]:
    """What a result's ``info`` says about the chosen labelling."""
    sc = lab.scene
    return {"assignment": {str(sc.objects[k].id): (None if j is None else sc.objects[j].id)
                           for k, j in enumerate(lab.goal_of)},
            "assignment_rule": lab.note}
