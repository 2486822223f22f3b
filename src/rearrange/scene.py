"""The immutable scene: workspace, obstacles, objects with start and goal poses; load, save, checks.

A scene is validated on construction (schema by pydantic, then the contract's well-formedness
rules), so a :class:`Scene` that exists is well-formed. Derived data (footprints, bodies, the
placement rules) are computed once, on first use.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictInt,
    StrictStr,
    model_validator,
)

from rearrange.errors import InputError, check_format, parse_model
from rearrange.geometry import (
    MAX_MAGNITUDE,
    Body,
    Finite,
    Layout,
    Pose,
    Rules,
    Shape,
    min_dimension,
    pose_array,
    shape_area,
)
from rearrange.io import read_json, write_json
from rearrange.placement import Footprints, conflict_pairs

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


class SceneObject(BaseModel):
    """An object to rearrange: its footprint and its start and goal poses."""

    model_config = _FROZEN
    id: ObjectId
    shape: Shape
    start: Pose
    goal: Pose

    @property
    def misplaced(self) -> bool:
        """True when the start pose is not the goal pose."""
        return not self.start.same(self.goal)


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

    @model_validator(mode="before")
    @classmethod
    def _extensions(cls, data: Any) -> Any:
        return _strip_extensions(data)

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
        d = self.model_dump(mode="json", exclude_none=True)
        if not self.obstacles:
            d.pop("obstacles", None)
        if not self.clearance:
            d.pop("clearance", None)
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
        cache: dict[Any, Body] = {}
        out = []
        for o in self.objects:
            if o.shape not in cache:
                cache[o.shape] = Body(o.shape)
            out.append(cache[o.shape])
        return tuple(out)

    @cached_property
    def rules(self) -> Rules:
        """Workspace, clearance and obstacle footprints."""
        w = self.workspace
        obs = Footprints.concat([Body(ob.shape).prints(pose_array([ob.pose]))
                                 for ob in self.obstacles])
        return Rules(w.xmin, w.ymin, w.xmax, w.ymax, self.clearance, obs)

    @cached_property
    def starts(self) -> NDArray[np.float64]:
        """``(n, 3)`` start poses."""
        return pose_array([o.start for o in self.objects])

    @cached_property
    def goals(self) -> NDArray[np.float64]:
        """``(n, 3)`` goal poses."""
        return pose_array([o.goal for o in self.objects])

    @cached_property
    def start_footprints(self) -> NDArray[np.object_]:
        """Start footprint per object."""
        return np.array(
            [b.footprint(o.start) for b, o in zip(self.bodies, self.objects, strict=True)],
            dtype=object,
        )

    @cached_property
    def goal_footprints(self) -> NDArray[np.object_]:
        """Goal footprint per object."""
        return np.array(
            [b.footprint(o.goal) for b, o in zip(self.bodies, self.objects, strict=True)],
            dtype=object,
        )

    @cached_property
    def start_prints(self) -> Footprints:
        """Start footprints for the placement rule (:mod:`rearrange.placement`)."""
        return self._prints(self.starts, self.start_footprints)

    @cached_property
    def goal_prints(self) -> Footprints:
        """Goal footprints for the placement rule (:mod:`rearrange.placement`)."""
        return self._prints(self.goals, self.goal_footprints)

    def _prints(self, poses: NDArray[np.float64], geoms: NDArray[np.object_]) -> Footprints:
        bodies = self.bodies
        return Footprints(
            np.array([b.kind for b in bodies], dtype=np.int8), poses,
            np.array([b.axes for b in bodies], dtype=float).reshape(-1, 2), self.areas, geoms)

    @cached_property
    def areas(self) -> NDArray[np.float64]:
        """True footprint area per object."""
        return np.array([b.area for b in self.bodies], dtype=float)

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
        return Layout(self.bodies, self.rules, self.starts if poses is None else poses)

    def replace(self, **changes: Any) -> Scene:
        """A new scene with some top-level fields changed (validated again)."""
        d = self.model_dump()
        d.update(changes)
        return Scene.model_validate(d)


def _pair_conflicts(prints: Footprints, clearance: float) -> list[tuple[int, int]]:
    a, b = conflict_pairs(prints, prints, clearance)
    keep = a < b
    return sorted(zip(a[keep].tolist(), b[keep].tolist(), strict=True))


def check_well_formed(scene: Scene) -> None:
    """Raise :class:`InputError` unless the scene is well-formed (contract, "Scene file")."""
    seen: dict[Any, int] = {}
    for k, o in enumerate(scene.objects):
        key = (type(o.id).__name__, o.id)
        if key in seen:
            raise InputError(
                f"objects[{k}].id", f"duplicate id {o.id!r} (also objects[{seen[key]}])"
            )
        seen[key] = k
    if not scene.objects:
        return
    rules = scene.rules
    for which in ("start", "goal"):
        poses = scene.starts if which == "start" else scene.goals
        for k, body in enumerate(scene.bodies):
            if not rules.inside(body.bounds(poses[k : k + 1]))[0]:
                raise InputError(f"objects[{k}].{which}", "footprint lies outside the workspace")
        prints = scene.start_prints if which == "start" else scene.goal_prints
        if len(rules.obstacles):
            lay = Layout(scene.bodies, rules, poses)
            for k in range(scene.n):
                lay.lift(k)
            for k in range(scene.n):
                why = lay.first_conflict(k, poses[k])
                if why is not None:
                    raise InputError(f"objects[{k}].{which}", f"overlaps obstacles[{why[1]}]")
        pairs = _pair_conflicts(prints, rules.clearance)
        if pairs:
            i, j = pairs[0]
            what = "is closer than the clearance to" if rules.clearance > 0 else "overlaps"
            raise InputError(
                f"objects[{j}].{which}",
                f"{what} objects[{i}] (id {scene.objects[i].id!r}) at its {which}",
            )
