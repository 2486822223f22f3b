"""The immutable scene: workspace, obstacles, objects with start and goal poses; load, save, checks.

A scene is validated on construction (schema by pydantic, then the contract's well-formedness
rules), so a :class:`Scene` that exists is well-formed. Derived data (footprints, bodies, the
placement rules) are computed once, on first use.
"""

from __future__ import annotations

import math
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import shapely
from numpy.typing import NDArray
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ModelWrapValidatorHandler,
    StrictBool,
    StrictInt,
    StrictStr,
    ValidationError,
    model_validator,
)

from rearrange.errors import InputError, check_format, parse_model
from rearrange.geometry import (
    MAX_MAGNITUDE,
    Body,
    Finite,
    Layout,
    Pose,
    Regions,
    Rules,
    Shape,
    min_dimension,
    pose_array,
    shape_area,
)
from rearrange.io import read_json, write_json
from rearrange.placement import (
    EMPTY,
    Footprints,
    conflict_pairs,
    conflicts,
    near_pairs,
    same_pose,
)

SCENE_FORMAT: Literal["rearrange-scene/1"] = "rearrange-scene/1"
ObjectId = StrictInt | StrictStr

_FROZEN = ConfigDict(frozen=True, extra="forbid")


class Workspace(BaseModel):
    """The axis-aligned work plane; every footprint lies inside it at every moment."""

    model_config = _FROZEN
    xmin: Finite
    ymin: Finite
    xmax: Finite
    ymax: Finite

    @model_validator(mode="after")
    def _ordered(self) -> Workspace:
        if self.xmax <= self.xmin:
            raise InputError("xmax", "must be > xmin")
        if self.ymax <= self.ymin:
            raise InputError("ymax", "must be > ymin")
        return self

    @property
    def width(self) -> float:
        """Extent along x."""
        return self.xmax - self.xmin

    @property
    def height(self) -> float:
        """Extent along y."""
        return self.ymax - self.ymin

    @property
    def area(self) -> float:
        """Area of the work plane."""
        return self.width * self.height


class Point(BaseModel):
    """A position in the plane (the tool's home)."""

    model_config = _FROZEN
    x: Finite
    y: Finite


class Obstacle(BaseModel):
    """A fixed footprint that is never moved and never overlapped."""

    model_config = _FROZEN
    shape: Shape
    pose: Pose = Pose(x=0.0, y=0.0)


class Region(BaseModel):
    """A buffer zone or a keep-out region (contract, "Optional problem variants")."""

    model_config = _FROZEN
    shape: Shape
    pose: Pose = Pose(x=0.0, y=0.0)


class SceneObject(BaseModel):
    """An object to rearrange: its footprint and its start and goal poses.

    Variants (docs/variants.md): ``goal`` None means the object has no goal; objects with the
    same ``class_`` (``"class"`` in files) are interchangeable and their goals form one set.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)
    id: ObjectId
    shape: Shape
    start: Pose
    goal: Pose | None
    class_: Annotated[StrictStr, Field(min_length=1)] | None = Field(None, alias="class")

    @property
    def target(self) -> Pose:
        """Its goal pose, or its start pose when it has no goal."""
        return self.start if self.goal is None else self.goal

    @property
    def misplaced(self) -> bool:
        """True when the object has a goal and the start pose is not it (for an object of a
        class this is its own goal; which goal it takes is a plan's choice)."""
        return self.goal is not None and not self.start.same(self.goal)


def _strip_extensions(data: Any) -> Any:
    """Drop ``x-`` keys (the contract's extension keys) from every mapping, recursively."""
    if isinstance(data, dict):
        return {
            k: _strip_extensions(v)
            for k, v in data.items()
            if not (isinstance(k, str) and k.startswith("x-"))
        }
    if isinstance(data, list):
        return [_strip_extensions(v) for v in data]
    return data


def _extension_refused(exc: ValidationError) -> bool:
    """Did validation refuse an ``x-`` key (an extension key the contract allows)?"""
    return any(e["type"] == "extra_forbidden" and e["loc"]
               and isinstance(e["loc"][-1], str) and e["loc"][-1].startswith("x-")
               for e in exc.errors(include_url=False, include_context=False))


class Scene(BaseModel):
    """A rearrangement problem (contract: ``rearrange-scene/1``). Immutable and well-formed.

    Objects are addressed by *index* internally (their order in the file) and by ``id`` in files.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")
    format: Literal["rearrange-scene/1"] = SCENE_FORMAT
    name: str = ""
    units: str | None = None
    workspace: Workspace
    home: Point | None = None
    clearance: Annotated[float, Field(allow_inf_nan=False, ge=0, le=MAX_MAGNITUDE)] = 0.0
    obstacles: tuple[Obstacle, ...] = ()
    objects: tuple[SceneObject, ...]
    buffer_zones: tuple[Region, ...] = ()
    buffers_in_workspace: StrictBool = True
    keep_out: tuple[Region, ...] = ()

    @model_validator(mode="wrap")
    @classmethod
    def _extensions(cls, data: Any, handler: ModelWrapValidatorHandler[Scene]) -> Scene:
        # Validate as given first; only when an ``x-`` key was refused, again without them.
        # (Stripping first walked every node of a file that rarely has any: 100,000 objects,
        # about 2 s.)
        try:
            return handler(data)
        except ValidationError as exc:
            if not _extension_refused(exc):
                raise
        return handler(_strip_extensions(data))

    @model_validator(mode="after")
    def _well_formed(self) -> Scene:
        check_well_formed(self)
        return self

    def __eq__(self, other: object) -> bool:
        # Field-wise; the cached derived data (numpy arrays) must not take part.
        if not isinstance(other, Scene):
            return NotImplemented
        return self.model_dump() == other.model_dump()

    __hash__ = BaseModel.__hash__

    # ---- loading and saving -------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Any, source: str | None = None) -> Scene:
        """Build a scene from parsed JSON; errors are :class:`InputError` naming the field."""
        return parse_model(cls, data, source)

    @classmethod
    def load(cls, path: str | Path) -> Scene:
        """Read a scene file."""
        data = read_json(path)
        check_format(data, SCENE_FORMAT, str(path))
        return cls.from_dict(data, str(path))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict; optional parts left out when empty."""
        d = self.model_dump(mode="json", exclude_none=True, by_alias=True)
        if not self.obstacles:
            d.pop("obstacles", None)
        if not self.clearance:
            d.pop("clearance", None)
        for key in ("buffer_zones", "keep_out"):
            if not d.get(key):
                d.pop(key, None)
        if self.buffers_in_workspace:
            d.pop("buffers_in_workspace", None)
        for k, o in enumerate(self.objects):
            if o.goal is None:
                od = d["objects"][k]
                d["objects"][k] = {"id": od["id"], "shape": od["shape"], "start": od["start"],
                                   "goal": None, **{x: od[x] for x in od if x == "class"}}
        return d

    def save(self, path: str | Path) -> None:
        """Write the scene atomically."""
        write_json(path, self.to_dict())

    # ---- derived ------------------------------------------------------------------------
    @cached_property
    def ids(self) -> tuple[int | str, ...]:
        """Object ids in file order."""
        return tuple(o.id for o in self.objects)

    @cached_property
    def index(self) -> dict[int | str, int]:
        """Object id -> index."""
        return {o.id: k for k, o in enumerate(self.objects)}

    @cached_property
    def bodies(self) -> tuple[Body, ...]:
        """Precomputed geometry per object."""
        # Keyed on the shape's type and field values: a tuple hashes and compares much faster
        # than the pydantic model (100,000 objects: 1 s less).
        cache: dict[Any, Body] = {}
        out = []
        for o in self.objects:
            sh = o.shape
            key = (type(sh), *sh.__dict__.values())
            body = cache.get(key)
            if body is None:
                body = cache[key] = Body(sh)
            out.append(body)
        return tuple(out)

    @cached_property
    def rules(self) -> Rules:
        """Workspace, clearance and obstacle footprints."""
        w = self.workspace
        obs = _region_prints(self.obstacles)
        regions = None
        if self.buffer_zones or self.keep_out or not self.buffers_in_workspace:
            regions = Regions(_region_prints(self.buffer_zones), _region_prints(self.keep_out),
                              self.buffers_in_workspace)
        return Rules(w.xmin, w.ymin, w.xmax, w.ymax, self.clearance, obs, regions)

    # ---- variants (docs/variants.md) ----------------------------------------------------
    @cached_property
    def variants(self) -> frozenset[str]:
        """The optional problem variants this scene uses: ``class``, ``no-goal``,
        ``buffer-zones`` (zones, or ``buffers_in_workspace`` false) and ``keep-out``."""
        out = set()
        if any(o.class_ is not None for o in self.objects):
            out.add("class")
        if any(o.goal is None for o in self.objects):
            out.add("no-goal")
        if self.buffer_zones or not self.buffers_in_workspace:
            out.add("buffer-zones")
        if self.keep_out:
            out.add("keep-out")
        return frozenset(out)

    @cached_property
    def classes(self) -> dict[str, tuple[int, ...]]:
        """Class name -> indices of its objects, in file order."""
        out: dict[str, list[int]] = {}
        for k, o in enumerate(self.objects):
            if o.class_ is not None:
                out.setdefault(o.class_, []).append(k)
        return {c: tuple(v) for c, v in out.items()}

    @cached_property
    def goal_sets(self) -> tuple[NDArray[np.float64], ...]:
        """Per object the ``(m, 3)`` goal poses a placement of it may fill: its own goal, every
        goal of its class, or none (no goal)."""
        own = [np.zeros((0, 3)) if o.goal is None else pose_array([o.goal])
               for o in self.objects]
        out = list(own)
        for members in self.classes.values():
            shared = np.vstack([own[k] for k in members])
            for k in members:
                out[k] = shared
        return tuple(out)

    @cached_property
    def groups(self) -> tuple[tuple[tuple[int, ...], tuple[int, ...]], ...]:
        """The interchangeable groups: ``(members, goal owners)`` per class, and one group per
        object without a class (its goal's owner is itself, or no owner without a goal). The
        goal poses a group must fill are those of its goal owners; every member may fill any."""
        out: list[tuple[tuple[int, ...], tuple[int, ...]]] = []
        for k, o in enumerate(self.objects):
            if o.class_ is None:
                out.append(((k,), () if o.goal is None else (k,)))
            elif self.classes[o.class_][0] == k:
                members = self.classes[o.class_]
                out.append((members, tuple(j for j in members
                                           if self.objects[j].goal is not None)))
        return tuple(out)

    def is_goal_pose(self, k: int, pose: Pose | tuple[float, float, float]) -> bool:
        """Is ``pose`` a goal pose of object ``k``'s class (its own goal for an object without
        a class)? A placement there is ``to = "goal"`` (contract)."""
        p = pose.as_tuple() if isinstance(pose, Pose) else pose
        return any(same_pose(g, p) for g in self.goal_sets[k])

    @cached_property
    def starts(self) -> NDArray[np.float64]:
        """``(n, 3)`` start poses."""
        return pose_array([o.start for o in self.objects])

    @cached_property
    def goals(self) -> NDArray[np.float64]:
        """``(n, 3)`` goal poses (the start pose of an object without a goal)."""
        return pose_array([o.target for o in self.objects])

    @cached_property
    def body_groups(self) -> tuple[tuple[Body, NDArray[np.intp]], ...]:
        """The objects grouped by body (one per distinct shape): ``(body, indices)``, in order
        of first appearance, so per-body work runs in batches."""
        where: dict[int, list[int]] = {}
        first: dict[int, Body] = {}
        for k, b in enumerate(self.bodies):
            where.setdefault(id(b), []).append(k)
            first.setdefault(id(b), b)
        return tuple((first[key], np.asarray(ks, dtype=np.intp)) for key, ks in where.items())

    def _footprints(self, poses: NDArray[np.float64]) -> NDArray[np.object_]:
        out = np.empty(self.n, dtype=object)
        for body, idx in self.body_groups:
            out[idx] = _outline_polygons(body, poses[idx])
        return out

    @cached_property
    def start_footprints(self) -> NDArray[np.object_]:
        """Start footprint per object."""
        return self._footprints(self.starts)

    @cached_property
    def goal_footprints(self) -> NDArray[np.object_]:
        """Goal footprint per object (the start footprint of an object without a goal)."""
        return self._footprints(self.goals)

    def bounds(self, poses: NDArray[np.float64]) -> NDArray[np.float64]:
        """Exact bounds ``(n, 4)`` of every object's true shape at ``poses`` ``(n, 3)``."""
        out = np.empty((self.n, 4))
        for body, idx in self.body_groups:
            out[idx] = body.bounds(poses[idx])
        return out

    @cached_property
    def start_prints(self) -> Footprints:
        """Start footprints for the placement rule (:mod:`rearrange.placement`)."""
        return self._prints(self.starts, self.start_footprints)

    @cached_property
    def goal_prints(self) -> Footprints:
        """Goal footprints for the placement rule (:mod:`rearrange.placement`)."""
        return self._prints(self.goals, self.goal_footprints)

    def _prints(self, poses: NDArray[np.float64], geoms: NDArray[np.object_]) -> Footprints:
        return Footprints(self.kinds, poses, self.axes, self.areas, geoms)

    @cached_property
    def kinds(self) -> NDArray[np.int8]:
        """Footprint kind per object (:data:`rearrange.placement.POLYGON`, ...)."""
        out = np.empty(self.n, dtype=np.int8)
        for body, idx in self.body_groups:
            out[idx] = body.kind
        return out

    @cached_property
    def axes(self) -> NDArray[np.float64]:
        """``(n, 2)`` semi-axes of curves (zeros for polygons)."""
        out = np.zeros((self.n, 2))
        for body, idx in self.body_groups:
            out[idx] = body.axes
        return out

    @cached_property
    def areas(self) -> NDArray[np.float64]:
        """True footprint area per object."""
        out = np.empty(self.n)
        for body, idx in self.body_groups:
            out[idx] = body.area
        return out

    @cached_property
    def misplaced(self) -> NDArray[np.bool_]:
        """Which objects are not at their goal at the start."""
        return np.array([o.misplaced for o in self.objects], dtype=bool)

    @property
    def n(self) -> int:
        """Number of objects."""
        return len(self.objects)

    @cached_property
    def min_dim(self) -> float:
        """Smallest dimension over all objects (the paper's ``min_dim(O)``, section 2.3)."""
        return min((min_dimension(o.shape) for o in self.objects), default=1.0)

    @cached_property
    def density(self) -> float:
        """Total object footprint area / workspace area (contract, "Metrics")."""
        return sum(shape_area(o.shape) for o in self.objects) / self.workspace.area

    def layout(self, poses: NDArray[np.float64] | None = None) -> Layout:
        """A fresh :class:`Layout` with every object at ``poses`` (default: the start poses)."""
        if poses is None:
            return Layout(self.bodies, self.rules, self.starts, self.goal_sets,
                          self.start_footprints)
        return Layout(self.bodies, self.rules, poses, self.goal_sets)

    def replace(self, **changes: Any) -> Scene:
        """A new scene with some top-level fields changed (validated again)."""
        d = self.model_dump()
        d.update(changes)
        return Scene.model_validate(d)


def _region_prints(regions: tuple[Obstacle, ...] | tuple[Region, ...]) -> Footprints:
    if not regions:
        return EMPTY
    return Footprints.concat([Body(r.shape).prints(pose_array([r.pose])) for r in regions])


def _outline_polygons(body: Body, poses: NDArray[np.float64]) -> NDArray[np.object_]:
    """``body``'s polygons at ``poses`` ``(k, 3)`` in one batch, with the very numbers of
    :meth:`Body.outline` one pose at a time (``math`` cos/sin, the same operations)."""
    rad = [math.radians(t) for t in poses[:, 2].tolist()]
    c = np.array([math.cos(t) for t in rad])[:, None]
    s = np.array([math.sin(t) for t in rad])[:, None]
    px, py = body.coords[None, :, 0], body.coords[None, :, 1]
    out = np.empty((len(poses), len(body.coords), 2))
    out[:, :, 0] = px * c - py * s + poses[:, 0:1]
    out[:, :, 1] = px * s + py * c + poses[:, 1:2]
    return np.asarray(shapely.polygons(out), dtype=object)


def _first_pair(qi: NDArray[np.intp], qj: NDArray[np.intp]) -> tuple[int, int] | None:
    """The lexicographically smallest pair ``(qi[m], qj[m])``, or None when there is none."""
    if len(qi) == 0:
        return None
    m = int(np.lexsort((qj, qi))[0])
    return int(qi[m]), int(qj[m])


def check_well_formed(scene: Scene) -> None:
    """Raise :class:`InputError` unless the scene is well-formed (contract, "Scene file").

    Checks in this order, each over all objects at once (batches per body, an STRtree for the
    pairs), and reports the first failure: duplicate ids, the variants' rules, then for the
    starts and then the goals: the workspace, the obstacles, the other objects; within a check
    the lowest object index (and the lowest obstacle or partner index) comes first.
    """
    seen: dict[Any, int] = {}
    for k, o in enumerate(scene.objects):
        key = (type(o.id).__name__, o.id)
        if key in seen:
            raise InputError(
                f"objects[{k}].id", f"duplicate id {o.id!r} (also objects[{seen[key]}])"
            )
        seen[key] = k
    _check_variants(scene)
    if not scene.objects:
        return
    rules = scene.rules
    clearance = rules.clearance
    for which in ("start", "goal"):
        poses = scene.starts if which == "start" else scene.goals
        # Objects without a goal have no goal footprint to check.
        ks = (np.arange(scene.n) if which == "start" else
              np.flatnonzero([o.goal is not None for o in scene.objects]))
        out = ks[~rules.inside(scene.bounds(poses)[ks])]
        if len(out):
            raise InputError(f"objects[{int(out[0])}].{which}",
                             "footprint lies outside the workspace")
        prints = (scene.start_prints if which == "start" else scene.goal_prints).take(ks)
        if len(rules.obstacles):
            hit = _first_pair(*conflict_pairs(prints, rules.obstacles, clearance))
            if hit is not None:
                raise InputError(f"objects[{int(ks[hit[0]])}].{which}",
                                 f"overlaps obstacles[{hit[1]}]")
        qi, qj = near_pairs(prints, prints, clearance)
        keep = qi < qj
        qi, qj = qi[keep], qj[keep]
        bad = conflicts(prints.take(qi), prints.take(qj), clearance)
        pair = _first_pair(qi[bad], qj[bad])
        if pair is not None:
            i, j = int(ks[pair[0]]), int(ks[pair[1]])
            what = "is closer than the clearance to" if clearance > 0 else "overlaps"
            raise InputError(
                f"objects[{j}].{which}",
                f"{what} objects[{i}] (id {scene.objects[i].id!r}) at its {which}",
            )


def _check_variants(scene: Scene) -> None:
    """The variants' own well-formedness (contract, "Optional problem variants")."""
    first: dict[str, int] = {}
    for k, o in enumerate(scene.objects):
        if o.class_ is None:
            continue
        j = first.setdefault(o.class_, k)
        if o.shape != scene.objects[j].shape:
            raise InputError(f"objects[{k}].shape",
                             f"differs from objects[{j}] of the same class {o.class_!r} "
                             "(objects of a class are interchangeable: one shape)")
    zones = scene.rules.regions.zones if scene.rules.regions is not None else EMPTY
    if len(zones) and len(scene.rules.obstacles):
        zi, oj = conflict_pairs(zones, scene.rules.obstacles, 0.0)
        if len(zi):
            first_hit = int(np.argmin(zi))
            raise InputError(f"buffer_zones[{int(zi[first_hit])}]",
                             f"overlaps obstacles[{int(oj[first_hit])}]")
