"""Import of foreign formats: TRLB arrangement pairs, heteTORO instances and the paper's tables.

:func:`convert` reads one or two files, tells the format from their content and returns a
well-formed :class:`~rearrange.scene.Scene`. Bad files raise :class:`~rearrange.errors.InputError`
naming the file and the field, e.g. ``start.json: point_list[3]: expected [x, y] numbers``.

Formats, with the keys found in the public files of TRLB (Gao, Feng, Huang, Yu, "Fast High-Quality
Tabletop Rearrangement in Bounded Workspace", ICRA 2022; repository ``arc-l/TRLB``):

* **TRLB arrangement** (``disk_experiments/arrangements``, ``stick_experiments/arrangements``): one
  JSON object per arrangement, an instance is a *pair* of files, start then goal, and object ``k``
  is entry ``k`` of both ``point_list`` s. Keys: ``Object_Shape`` (``"disc"``; sticks are written
  as ``"cuboid"``, and ``"stick"`` is accepted too), ``Object_Radius`` (discs),
  ``Object_Length`` and ``Object_Width`` (sticks: a rectangle, length along the heading, as in
  TRLB's ``poly_stick``), ``Workspace_Width``, ``Workspace_Height`` (the workspace is
  ``[0, W] x [0, H]``), ``number_of_objects`` (checked against the list when present),
  ``Workspace_Density`` (informational) and ``point_list``: ``[x, y]`` per disc, ``[x, y,
  theta_radians]`` per stick. Without ``Object_Shape`` the shape follows from the size keys. The
  two files must agree on shape, sizes, workspace and object count.
* **heteTORO instance** (``hetrogenous_objects/instances``, Gao et al., IROS 2023): one JSON file
  with ``Workspace_Width``, ``Workspace_Height``, optional ``Workspace_Density`` and
  ``number_of_objects``, and ``object_list`` of ``{"Object_Shape": "cuboid" | "disc",
  "Object_Length": l, "Object_Width": w, "initial_pose": [x, y, theta_radians], "goal_pose":
  [...]}``. A cuboid is an ``l x w`` rectangle with ``l`` along the heading; a ``"disc"`` is an
  ellipse with full axes ``l`` (along the heading) and ``w`` (TRLB draws it with matplotlib's
  ``Ellipse(center, l, w, angle)``). TRLB's general shapes (``tetris_*``, ``Ycb*``) live in its own
  mesh library and are refused with a clear error.
* **The paper's tables** (Tables 2 and 3 of the seed paper): text rows ``ID x y theta``, separated
  by whitespace, tabs, commas or ``|`` (a markdown table works; its rule line is skipped), one
  optional header line, ``#`` comments. Either two files (start, then goal; rows are matched by
  ID, so the goal rows may come in any order, as in Table 3) or one file with
  ``ID x0 y0 theta0 xT yT thetaT`` rows. The tables carry no footprints: shapes come from the
  ``shapes`` scene, matched by id, and so do its workspace, units, home, clearance and obstacles;
  without it the bundled example (:func:`rearrange.api.example_scene`, the paper's Fig. 1 objects)
  provides them, and an ID it does not know is an error asking for shapes.
* A native ``rearrange-scene/1`` file is accepted as it is.

Numbers are kept exactly (positions, sizes), with one conversion: TRLB and heteTORO headings are
radians and become degrees via :func:`math.degrees` (a scene's ``theta`` is in degrees). The
paper's tables are already in degrees (Table 2 lists -4, 22, -80, ...; the bundled example uses
the same values), so their ``theta`` is kept as written. Object ids are the 0-based list indices
for TRLB and heteTORO (TRLB's own object labels) and the tables' IDs for the paper's tables.

Every converted scene passes the scene's own well-formedness checks; when it does not (two
footprints overlap, one leaves the workspace), that error names the file and the foreign field.
Note that TRLB's generators tested overlap on coarse polygons (12-gons for discs, 8-gons for
ellipses), so a dense TRLB file can hold true circles or ellipses that overlap slightly; such a
file is rejected, not silently repaired.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rearrange.api import example_scene
from rearrange.errors import InputError
from rearrange.io import parse_json, read_text
from rearrange.scene import SCENE_FORMAT, Scene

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

_SEPARATORS = re.compile(r"[\s,|]+")
_RULE_LINE = re.compile(r"^[\s|:+=-]+$")
_INTEGER = re.compile(r"^[+-]?\d+$")


def convert(
    paths: Sequence[str | Path], shapes: Scene | None = None, name: str | None = None
) -> Scene:
    """Convert foreign files into a well-formed scene; the format is told from the content.

    ``paths``: a TRLB start and goal pair, one heteTORO instance, one or two paper tables, or one
    native scene. ``shapes`` gives the footprints (and workspace) of the paper's tables, matched by
    id (default: the bundled example). ``name`` names the scene (default: from the file names).
    Raises :class:`InputError` naming the file and the field.
    """
    files = [_read(p) for p in paths]
    if not files:
        raise InputError(
            "",
            "no input files (give a TRLB start and goal pair, a heteTORO instance "
            "or the paper's tables)",
        )
    if len(files) > 2:
        raise InputError(
            "",
            f"{len(files)} files given; every format takes one or two "
            f"({', '.join(f.source for f in files)})",
        )
    kinds = [f.kind for f in files]
    if len(set(kinds)) > 1:
        raise InputError(
            "",
            f"is {_KIND_NAMES[kinds[1]]}, but {files[0].source} is "
            f"{_KIND_NAMES[kinds[0]]}; give files of one format",
            files[1].source,
        )
    kind = kinds[0]
    if kind == "trlb":
        if len(files) != 2:
            raise InputError(
                "point_list",
                "a TRLB arrangement is one half of an instance: give "
                "the start file and then the goal file",
                files[0].source,
            )
        return _from_trlb(files[0], files[1], name)
    if kind == "table":
        return _from_tables(files, shapes, name)
    if len(files) != 1:
        raise InputError(
            "",
            f"{_KIND_NAMES[kind]} is a whole instance in one file; got {len(files)} files",
            files[1].source,
        )
    if kind == "hetetoro":
        return _from_hetetoro(files[0], name)
    scene = Scene.from_dict(files[0].data, files[0].source)
    return scene.replace(name=name) if name is not None else scene


# ---- reading ------------------------------------------------------------------------------------

_KIND_NAMES = {
    "trlb": "a TRLB arrangement",
    "hetetoro": "a heteTORO instance",
    "table": "a table of poses",
    "scene": "a rearrange scene",
}


@dataclass(frozen=True)
class _ForeignFile:
    """One input file: where it came from, its format and its parsed content."""

    source: str
    stem: str
    kind: str  # "trlb", "hetetoro", "table" or "scene"
    data: Any  # parsed JSON, or the text of a table


def _read(path: str | Path) -> _ForeignFile:
    src = str(path)
    p = Path(path)
    # io.read_text: size cap, UTF-8 (spreadsheet exports often start with a byte-order mark).
    text = read_text(path)
    stripped = text.lstrip()
    if not stripped.startswith(("{", "[")):
        if not stripped:
            raise InputError("", "is empty", src)
        return _ForeignFile(src, p.stem, "table", text)
    data = parse_json(text, src)
    if isinstance(data, dict):
        if "object_list" in data:
            return _ForeignFile(src, p.stem, "hetetoro", data)
        if "point_list" in data:
            return _ForeignFile(src, p.stem, "trlb", data)
        if data.get("format") == SCENE_FORMAT or ("workspace" in data and "objects" in data):
            return _ForeignFile(src, p.stem, "scene", data)
    raise InputError(
        "(top level)",
        "unknown format: expected a TRLB arrangement (point_list), a "
        "heteTORO instance (object_list) or a rearrange scene",
        src,
    )


def _number(value: Any, field: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(field, f"must be a finite number, got {value!r}", source)
    return float(value)


def _size(data: dict[str, Any], key: str, source: str) -> float:
    if key not in data:
        raise InputError(key, "required field is missing", source)
    v = _number(data[key], key, source)
    if v <= 0:
        raise InputError(key, f"must be > 0, got {v:g}", source)
    return v


def _unknown_keys(data: dict[str, Any], known: Sequence[str], where: str, source: str) -> None:
    for key in data:
        if key not in known:
            field = f"{where}.{key}" if where else str(key)
            raise InputError(field, f"unknown field (known: {', '.join(known)})", source)


def _pose(value: Any, field: str, source: str, length: int) -> tuple[float, float, float]:
    """``[x, y]`` or ``[x, y, theta_radians]`` -> ``(x, y, theta_degrees)``."""
    want = "[x, y]" if length == 2 else "[x, y, theta]"
    if (
        not isinstance(value, list)
        or len(value) != length
        or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
    ):
        raise InputError(field, f"expected {want} numbers, got {_show(value)}", source)
    if not all(math.isfinite(v) for v in value):
        raise InputError(field, f"expected {want} finite numbers, got {_show(value)}", source)
    theta = math.degrees(value[2]) if length == 3 else 0.0
    return (float(value[0]), float(value[1]), theta)


def _show(value: Any) -> str:
    text = json.dumps(value) if isinstance(value, list | dict | str | int | float) else repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _num(v: float) -> str:
    """A number as the file wrote it (``11``, ``79.78845608028654``), full precision."""
    return str(int(v)) if v.is_integer() and abs(v) < 1e15 else repr(v)


def _pose_dict(p: tuple[float, float, float]) -> dict[str, float]:
    return {"x": p[0], "y": p[1], "theta": p[2]}


def _workspace(data: dict[str, Any], source: str) -> dict[str, float]:
    if "Workspace_Density" in data:  # informational, but a number that means something
        _number(data["Workspace_Density"], "Workspace_Density", source)
    return {
        "xmin": 0.0,
        "ymin": 0.0,
        "xmax": _size(data, "Workspace_Width", source),
        "ymax": _size(data, "Workspace_Height", source),
    }


# ---- scene errors, pointed back at the foreign file ---------------------------------------------

_OBJECT_FIELD = re.compile(r"^objects\[(\d+)\]\.(start|goal)(.*)$")

Locate = Callable[[int, str], tuple[str, str]]


#: Where a TRLB or heteTORO file keeps what a scene calls ``workspace.xmax`` / ``ymax``.
_WORKSPACE_KEYS = {"workspace.xmax": "Workspace_Width", "workspace.ymax": "Workspace_Height"}


def _build(data: dict[str, Any], locate: Locate, fallback: str, foreign: bool = True) -> Scene:
    """``Scene.from_dict`` whose well-formedness errors name the foreign file and field.

    ``locate(index, "start"|"goal")`` gives ``(file, field)`` of an object's pose; other errors
    name ``fallback`` (and the TRLB/heteTORO workspace key when ``foreign``).
    """
    try:
        return Scene.from_dict(data)
    except InputError as err:
        m = _OBJECT_FIELD.match(err.field)
        if m is None:
            field = _WORKSPACE_KEYS.get(err.field, err.field) if foreign else err.field
            raise InputError(field, err.message, fallback) from None
        source, field = locate(int(m.group(1)), m.group(2))
        raise InputError(field, err.message, source) from None


# ---- TRLB ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Arrangement:
    shape: dict[str, Any]
    sizes: tuple[tuple[str, float], ...]
    workspace: dict[str, float]
    poses: list[tuple[float, float, float]]


def _trlb_arrangement(f: _ForeignFile) -> _Arrangement:
    data: dict[str, Any] = f.data
    src = f.source
    _unknown_keys(data, TRLB_KEYS, "", src)
    kind = data.get("Object_Shape")
    if kind is None:
        kind = "disc" if "Object_Radius" in data else "cuboid"
    if kind not in ("disc", "cuboid", "stick"):
        raise InputError(
            "Object_Shape", f"must be 'disc' or 'cuboid' (a stick), got {_show(kind)}", src
        )
    if kind == "disc":
        r = _size(data, "Object_Radius", src)
        shape: dict[str, Any] = {"type": "circle", "radius": r}
        sizes: tuple[tuple[str, float], ...] = (("Object_Radius", r),)
        length = 2
    else:
        ln, wd = _size(data, "Object_Length", src), _size(data, "Object_Width", src)
        shape = {"type": "rectangle", "width": ln, "height": wd}
        sizes = (("Object_Length", ln), ("Object_Width", wd))
        length = 3
    points = data["point_list"]
    if not isinstance(points, list):
        raise InputError("point_list", f"must be a list of points, got {_show(points)}", src)
    poses = [_pose(p, f"point_list[{k}]", src, length) for k, p in enumerate(points)]
    if "number_of_objects" in data:
        count = data["number_of_objects"]
        if isinstance(count, bool) or not isinstance(count, int) or count != len(points):
            raise InputError(
                "number_of_objects",
                f"is {_show(count)} but point_list has {len(points)} entries",
                src,
            )
    return _Arrangement(shape, sizes, _workspace(data, src), poses)


def _from_trlb(start: _ForeignFile, goal: _ForeignFile, name: str | None = None) -> Scene:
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
                f"is {_num(vb)} but {start.source} has {_num(va)}; both arrangements "
                "must hold the same objects",
                src,
            )
    for key, ws in (("Workspace_Width", "xmax"), ("Workspace_Height", "ymax")):
        if a.workspace[ws] != b.workspace[ws]:
            raise InputError(
                key,
                f"is {_num(b.workspace[ws])} but {start.source} has {_num(a.workspace[ws])}",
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
        {"id": k, "shape": a.shape, "start": _pose_dict(p), "goal": _pose_dict(q)}
        for k, (p, q) in enumerate(zip(a.poses, b.poses, strict=True))
    ]
    data = {
        "name": name if name is not None else f"{start.stem}-to-{goal.stem}",
        "workspace": a.workspace,
        "objects": objects,
    }

    def locate(k: int, which: str) -> tuple[str, str]:
        return (start.source if which == "start" else goal.source, f"point_list[{k}]")

    return _build(data, locate, start.source)


# ---- heteTORO -----------------------------------------------------------------------------------


def _from_hetetoro(f: _ForeignFile, name: str | None = None) -> Scene:
    """A scene from a heteTORO instance (see the module docstring for the keys)."""
    data: dict[str, Any] = f.data
    src = f.source
    _unknown_keys(data, HETETORO_KEYS, "", src)
    workspace = _workspace(data, src)
    items = data["object_list"]
    if not isinstance(items, list):
        raise InputError("object_list", f"must be a list of objects, got {_show(items)}", src)
    if "number_of_objects" in data:
        count = data["number_of_objects"]
        if isinstance(count, bool) or not isinstance(count, int) or count != len(items):
            raise InputError(
                "number_of_objects",
                f"is {_show(count)} but object_list has {len(items)} entries",
                src,
            )
    objects = []
    for k, item in enumerate(items):
        where = f"object_list[{k}]"
        if not isinstance(item, dict):
            raise InputError(where, f"must be an object, got {_show(item)}", src)
        _unknown_keys(item, HETETORO_OBJECT_KEYS, where, src)
        for key in HETETORO_OBJECT_KEYS:
            if key not in item:
                raise InputError(f"{where}.{key}", "required field is missing", src)
        kind = item["Object_Shape"]
        if kind not in ("cuboid", "disc"):
            raise InputError(
                f"{where}.Object_Shape",
                f"{_show(kind)} cannot be imported: only "
                "'cuboid' and 'disc' have their outline in the file (TRLB's general "
                "shapes live in its mesh library)",
                src,
            )
        sizes = {
            key: _number(item[key], f"{where}.{key}", src)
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
        start = _pose(item["initial_pose"], f"{where}.initial_pose", src, 3)
        goal = _pose(item["goal_pose"], f"{where}.goal_pose", src, 3)
        objects.append(
            {"id": k, "shape": shape, "start": _pose_dict(start), "goal": _pose_dict(goal)}
        )
    scene = {
        "name": name if name is not None else f.stem,
        "workspace": workspace,
        "objects": objects,
    }

    def locate(k: int, which: str) -> tuple[str, str]:
        return (src, f"object_list[{k}].{'initial_pose' if which == 'start' else 'goal_pose'}")

    return _build(scene, locate, src)


# ---- the paper's tables -------------------------------------------------------------------------


@dataclass(frozen=True)
class _Row:
    line: int
    id: int | str
    values: tuple[float, ...]


def _rows(f: _ForeignFile) -> list[_Row]:
    """The data rows of a table: each an ``ID`` and 3 or 6 numbers; one optional header first."""
    rows: list[_Row] = []
    header_seen = False
    width = 0
    for number, raw in enumerate(str(f.data).splitlines(), start=1):
        text = raw.split("#", 1)[0].strip()
        if not text or _RULE_LINE.match(text):
            continue
        tokens = [t for t in _SEPARATORS.split(text) if t]
        values = [_float(t) for t in tokens[1:]]
        if not rows and not header_seen and all(_float(t) is None for t in tokens):
            # A header names the columns and holds no number at all.
            header_seen = True
            continue
        if len(tokens) == 1 or any(v is None for v in values):
            bad = next((t for t, v in zip(tokens[1:], values, strict=True) if v is None), None)
            got = f"got {bad!r}" if bad is not None else "got none"
            raise InputError(f"line {number}", f"expected numbers after the ID, {got}", f.source)
        if len(values) not in (3, 6):
            raise InputError(
                f"line {number}",
                "expected 'ID x y theta' (4 columns) or "
                f"'ID x0 y0 theta0 xT yT thetaT' (7 columns), got {len(tokens)}",
                f.source,
            )
        if width and len(values) != width:
            raise InputError(
                f"line {number}",
                f"has {len(tokens)} columns but the rows above have {width + 1}",
                f.source,
            )
        width = len(values)
        ident = int(tokens[0]) if _INTEGER.match(tokens[0]) else tokens[0]
        rows.append(_Row(number, ident, tuple(v for v in values if v is not None)))
    if not rows:
        raise InputError("", "no rows of 'ID x y theta' found", f.source)
    seen: dict[Any, int] = {}
    for row in rows:
        if row.id in seen:
            raise InputError(
                f"line {row.line}",
                f"ID {row.id!r} appears twice (also line {seen[row.id]})",
                f.source,
            )
        seen[row.id] = row.line
    return rows


def _float(token: str) -> float | None:
    try:
        v = float(token)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def _from_tables(
    files: Sequence[_ForeignFile], shapes: Scene | None = None, name: str | None = None
) -> Scene:
    """A scene from the paper's tables: ``ID x y theta`` rows, start and goal in two files or in
    ``ID x0 y0 theta0 xT yT thetaT`` columns of one; footprints from ``shapes`` (matched by id)
    or the bundled example. ``theta`` is in degrees, as in the paper."""
    template = shapes if shapes is not None else example_scene()
    where = "the shapes scene" if shapes is not None else "the bundled example"
    first = files[0]
    start_rows = _rows(first)
    wide = len(start_rows[0].values) == 6
    if len(files) == 1 and not wide:
        raise InputError(
            "",
            "holds only one pose per object ('ID x y theta'): give the goal file "
            "too, or use 'ID x0 y0 theta0 xT yT thetaT' columns",
            first.source,
        )
    if len(files) == 2 and wide:
        raise InputError(
            "",
            "has start and goal columns already; give it alone, or give two "
            "files of 'ID x y theta' rows",
            first.source,
        )
    starts = {r.id: (r.values[:3], first.source, r.line) for r in start_rows}
    goals: dict[Any, tuple[tuple[float, ...], str, int]]
    if wide:
        goals = {r.id: (r.values[3:], first.source, r.line) for r in start_rows}
    else:
        second = files[1]
        goal_rows = _rows(second)
        if len(goal_rows[0].values) != 3:
            raise InputError(
                "",
                "has start and goal columns, but a goal file holds 'ID x y theta' rows",
                second.source,
            )
        goals = {r.id: (r.values, second.source, r.line) for r in goal_rows}
        for r in goal_rows:
            if r.id not in starts:
                raise InputError(
                    f"line {r.line}", f"ID {r.id!r} is not in {first.source}", second.source
                )
        for r in start_rows:
            if r.id not in goals:
                raise InputError(
                    "",
                    f"ID {r.id!r} is missing ({first.source} has it on line {r.line})",
                    second.source,
                )
    lookup = _id_lookup(template)
    objects = []
    for r in start_rows:
        obj = lookup(r.id)
        if obj is None:
            known = ", ".join(str(i) for i in template.ids[:12])
            raise InputError(
                f"line {r.line}",
                f"ID {r.id!r} has no shape in {where} (ids: "
                f"{known}); give a scene that defines its footprint",
                first.source,
            )
        s, g = starts[r.id][0], goals[r.id][0]
        objects.append(
            {
                "id": obj.id,
                "shape": obj.shape.model_dump(),
                "start": {"x": s[0], "y": s[1], "theta": s[2]},
                "goal": {"x": g[0], "y": g[1], "theta": g[2]},
            }
        )
    stems = [f.stem for f in files]
    data = template.model_dump(exclude={"objects", "name", "format"})
    data.update(name=name if name is not None else "-".join(stems), objects=objects)
    row_of = [r.id for r in start_rows]

    def locate(k: int, which: str) -> tuple[str, str]:
        _, source, line = (starts if which == "start" else goals)[row_of[k]]
        return source, f"line {line}"

    return _build(data, locate, first.source, foreign=False)


def _id_lookup(scene: Scene) -> Callable[[int | str], Any]:
    """Find a scene object by a table ID: the same value first, else the same text."""
    by_text: dict[str, Any] = {}
    for o in scene.objects:
        by_text.setdefault(str(o.id), o)

    def find(ident: int | str) -> Any:
        k = scene.index.get(ident)
        if k is not None and type(scene.objects[k].id) is type(ident):
            return scene.objects[k]
        return by_text.get(str(ident))

    return find
