"""The paper's tables (Tables 2 and 3): ``ID x y theta`` rows; footprints from a shapes scene."""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from rearrange.errors import InputError
from rearrange.examples import example_scene
from rearrange.formats._common import ForeignFile, build
from rearrange.scene import Scene

_SEPARATORS = re.compile(r"[\s,|]+")
_RULE_LINE = re.compile(r"^[\s|:+=-]+$")
_INTEGER = re.compile(r"^[+-]?\d+$")


@dataclass(frozen=True)
class _Row:
    line: int
    id: int | str
    values: tuple[float, ...]


def _rows(f: ForeignFile) -> list[_Row]:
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


def from_tables(
    files: Sequence[ForeignFile], shapes: Scene | None = None, name: str | None = None
) -> Scene:
    """A scene from the paper's tables: ``ID x y theta`` rows, start and goal in two files or in
    ``ID x0 y0 theta0 xT yT thetaT`` columns of one; footprints from ``shapes`` (matched by id)
    or the bundled example. ``theta`` is in degrees, as in the paper."""
    template = shapes if shapes is not None else _example()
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

    return build(data, locate, first.source, foreign=False)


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


def convert(files: Sequence[ForeignFile], shapes: Scene | None, name: str | None) -> Scene:
    """The scene of one or two table files (:func:`from_tables`)."""
    return from_tables(files, shapes, name)


def _example() -> Scene:
    return example_scene()
