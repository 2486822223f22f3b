"""TRLB disc and stick arrangements (Gao et al., ICRA 2022): a start and a goal file."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from rearrange.errors import InputError
from rearrange.formats._common import (
    ForeignFile,
    build,
    num,
    pose,
    pose_dict,
    show,
    size,
    unknown_keys,
    workspace,
)
from rearrange.scene import Scene

#: Keys of a TRLB arrangement file.
TRLB_KEYS = (
    "Object_Shape",
    "Object_Radius",
    "Object_Length",
    "Object_Width",
    "Workspace_Width",
    "Workspace_Height",
    "Workspace_Density",
    "number_of_objects",
    "point_list",
)

@dataclass(frozen=True)
class _Arrangement:
    shape: dict[str, Any]
    sizes: tuple[tuple[str, float], ...]
    workspace: dict[str, float]
    poses: list[tuple[float, float, float]]


def _trlb_arrangement(f: ForeignFile) -> _Arrangement:
    data: dict[str, Any] = f.data
    src = f.source
    unknown_keys(data, TRLB_KEYS, "", src)
    kind = data.get("Object_Shape")
    if kind is None:
        kind = "disc" if "Object_Radius" in data else "cuboid"
    if kind not in ("disc", "cuboid", "stick"):
        raise InputError(
            "Object_Shape", f"must be 'disc' or 'cuboid' (a stick), got {show(kind)}", src
        )
    if kind == "disc":
        r = size(data, "Object_Radius", src)
        shape: dict[str, Any] = {"type": "circle", "radius": r}
        sizes: tuple[tuple[str, float], ...] = (("Object_Radius", r),)
        length = 2
    else:
        ln, wd = size(data, "Object_Length", src), size(data, "Object_Width", src)
        shape = {"type": "rectangle", "width": ln, "height": wd}
        sizes = (("Object_Length", ln), ("Object_Width", wd))
        length = 3
    points = data["point_list"]
    if not isinstance(points, list):
        raise InputError("point_list", f"must be a list of points, got {show(points)}", src)
    poses = [pose(p, f"point_list[{k}]", src, length) for k, p in enumerate(points)]
    if "number_of_objects" in data:
        count = data["number_of_objects"]
        if isinstance(count, bool) or not isinstance(count, int) or count != len(points):
            raise InputError(
                "number_of_objects",
                f"is {show(count)} but point_list has {len(points)} entries",
                src,
            )
    return _Arrangement(shape, sizes, workspace(data, src), poses)


def from_trlb(start: ForeignFile, goal: ForeignFile, name: str | None = None) -> Scene:
    """A scene from a TRLB start and goal arrangement (see the module docstring for the keys)."""
    a, b = _trlb_arrangement(start), _trlb_arrangement(goal)
    src = goal.source
    if a.shape["type"] != b.shape["type"]:
        what = {"circle": "discs", "rectangle": "sticks"}
        raise InputError(
            "Object_Shape",
            f"holds {what[b.shape['type']]} but {start.source} holds {what[a.shape['type']]}",
            src,
        )
    for (key, va), (_, vb) in zip(a.sizes, b.sizes, strict=True):
        if not math.isclose(va, vb, rel_tol=1e-9):
            raise InputError(
                key,
                f"is {num(vb)} but {start.source} has {num(va)}; both arrangements "
                "must hold the same objects",
                src,
            )
    for key, ws in (("Workspace_Width", "xmax"), ("Workspace_Height", "ymax")):
        if a.workspace[ws] != b.workspace[ws]:
            raise InputError(
                key,
                f"is {num(b.workspace[ws])} but {start.source} has {num(a.workspace[ws])}",
                src,
            )
    if len(a.poses) != len(b.poses):
        raise InputError(
            "point_list",
            f"has {len(b.poses)} objects but {start.source} has "
            f"{len(a.poses)}; object k is entry k of both lists",
            src,
        )
    objects = [
        {"id": k, "shape": a.shape, "start": pose_dict(p), "goal": pose_dict(q)}
        for k, (p, q) in enumerate(zip(a.poses, b.poses, strict=True))
    ]
    data = {
        "name": name if name is not None else f"{start.stem}-to-{goal.stem}",
        "workspace": a.workspace,
        "objects": objects,
    }

    def locate(k: int, which: str) -> tuple[str, str]:
        return (start.source if which == "start" else goal.source, f"point_list[{k}]")

    return build(data, locate, start.source)


def convert(files: Sequence[ForeignFile], shapes: Scene | None, name: str | None) -> Scene:
    """The scene of a start and a goal arrangement file (``shapes`` is not used)."""
    if len(files) != 2:
        raise InputError(
            "point_list",
            "a TRLB arrangement is one half of an instance: give "
            "the start file and then the goal file",
            files[0].source,
        )
    return from_trlb(files[0], files[1], name)
