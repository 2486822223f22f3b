"""heteTORO instances (Gao et al., IROS 2023): cuboids and elliptic discs in one file."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rearrange.errors import InputError
from rearrange.formats._common import (
    ForeignFile,
    build,
    number,
    one_file,
    pose,
    pose_dict,
    show,
    unknown_keys,
    workspace,
)
from rearrange.scene import Scene

#: Top-level keys of a heteTORO instance file.
HETETORO_KEYS = (
    "Workspace_Width",
    "Workspace_Height",
    "Workspace_Density",
    "number_of_objects",
    "object_list",
)
#: Keys of one heteTORO object.
HETETORO_OBJECT_KEYS = (
    "Object_Shape",
    "Object_Length",
    "Object_Width",
    "initial_pose",
    "goal_pose",
)


def from_hetetoro(f: ForeignFile, name: str | None = None) -> Scene:
    """A scene from a heteTORO instance (see the module docstring for the keys)."""
    data: dict[str, Any] = f.data
    src = f.source
    unknown_keys(data, HETETORO_KEYS, "", src)
    plane = workspace(data, src)
    items = data["object_list"]
    if not isinstance(items, list):
        raise InputError("object_list", f"must be a list of objects, got {show(items)}", src)
    if "number_of_objects" in data:
        count = data["number_of_objects"]
        if isinstance(count, bool) or not isinstance(count, int) or count != len(items):
            raise InputError(
                "number_of_objects",
                f"is {show(count)} but object_list has {len(items)} entries",
                src,
            )
    objects = []
    for k, item in enumerate(items):
        where = f"object_list[{k}]"
        if not isinstance(item, dict):
            raise InputError(where, f"must be an object, got {show(item)}", src)
        unknown_keys(item, HETETORO_OBJECT_KEYS, where, src)
        for key in HETETORO_OBJECT_KEYS:
            if key not in item:
                raise InputError(f"{where}.{key}", "required field is missing", src)
        kind = item["Object_Shape"]
        if kind not in ("cuboid", "disc"):
            raise InputError(
                f"{where}.Object_Shape",
                f"{show(kind)} cannot be imported: only "
                "'cuboid' and 'disc' have their outline in the file (TRLB's general "
                "shapes live in its mesh library)",
                src,
            )
        sizes = {
            key: number(item[key], f"{where}.{key}", src)
            for key in ("Object_Length", "Object_Width")
        }
        for key, v in sizes.items():
            if v <= 0:
                raise InputError(f"{where}.{key}", f"must be > 0, got {v:g}", src)
        ln, wd = sizes["Object_Length"], sizes["Object_Width"]
        shape = (
            {"type": "rectangle", "width": ln, "height": wd}
            if kind == "cuboid"
            else {"type": "ellipse", "width": ln, "height": wd}
        )
        start = pose(item["initial_pose"], f"{where}.initial_pose", src, 3)
        goal = pose(item["goal_pose"], f"{where}.goal_pose", src, 3)
        objects.append(
            {"id": k, "shape": shape, "start": pose_dict(start), "goal": pose_dict(goal)}
        )
    scene = {
        "name": name if name is not None else f.stem,
        "workspace": plane,
        "objects": objects,
    }

    def locate(k: int, which: str) -> tuple[str, str]:
        return (src, f"object_list[{k}].{'initial_pose' if which == 'start' else 'goal_pose'}")

    return build(scene, locate, src)


def convert(files: Sequence[ForeignFile], shapes: Scene | None, name: str | None) -> Scene:
    """The scene of one instance file (``shapes`` is not used)."""
    return from_hetetoro(one_file(files, "a heteTORO instance"), name)
